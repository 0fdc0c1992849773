"""Task-motion planning (TMKit's IDTMP loop), ROS-free.

:class:`TampSession` (:mod:`.session`) sets up a scene once and solves many goals;
:func:`plan_tamp` is a one-shot session. :mod:`.options` holds what a call takes and gives.
"""

from .options import STATUSES, TampOptions, TampResult, TampStats
from .session import IMPROVE_FACTOR, IMPROVE_MIN_SEARCH, TampSession, improve_deadlines, plan_tamp

__all__ = [
    "IMPROVE_FACTOR",
    "IMPROVE_MIN_SEARCH",
    "STATUSES",
    "TampOptions",
    "TampResult",
    "TampSession",
    "TampStats",
    "improve_deadlines",
    "plan_tamp",
]
