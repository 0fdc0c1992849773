"""Former home of the bag I/O, kept until every importer uses :mod:`tmkit_executor.bag`."""

from .bag import *  # noqa: F403
from .bag import __all__  # noqa: F401
