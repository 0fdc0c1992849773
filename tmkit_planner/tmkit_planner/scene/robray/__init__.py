"""Amino/TMKit ``.robray`` scene files (ROS-free).

A robray file is a sequence of statements (amino's curly-brace scene syntax):

* ``include "FILE";`` -- the statements of FILE (relative to the including file),
* ``def NAME EXPR;`` -- a numeric constant; ``EXPR`` uses ``+ - * /``, ``^``/``**``,
  parentheses, numbers, earlier ``def`` names and the built-ins ``pi``/``π`` and
  ``deg`` (= pi/180),
* ``class NAME { ATTR VALUE; ... }`` -- named geometry attributes; ``isa OTHER;``
  takes another class's attributes (later ``isa`` wins over earlier ones, a
  statement's own attributes over every class).  ``isa surface``/``moveable``/
  ``stackable`` are the frame types even when no class of that name exists,
* ``frame NAME { parent P; translation [x,y,z]; rpy [r,p,y]; quaternion [x,y,z,w];
  geometry { ... } frame CHILD { ... } }`` -- a fixed frame (parent default
  ``world``, or the enclosing frame for a nested one); ``geometry`` takes
  ``shape`` (box, sphere, cylinder) or ``mesh "FILE"``, ``dimension``,
  ``radius``, ``height``, ``color``, ``alpha``, ``scale``, ``isa``,
* ``allow_collision "A" "B";`` -- names in amino's form (see
  :func:`tmkit_planner.scene.map_amino_name`),
* comments ``# ...``, ``// ...`` and ``/* ... */``.

:func:`parse_file` returns a :class:`RobrayScene`; every problem raises
:class:`RobrayError` located as ``FILE:LINE:COL``.  Amino's cylinders stand on
their frame's origin (they extend along +z); :mod:`.toscene` converts the frames
to this project's scene frames and centred geometry.

Modules: :mod:`.nodes` (what files parse into, located errors), :mod:`.lexer`,
:mod:`.values` (property values), :mod:`.parser`, :mod:`.toscene`.
"""

from .nodes import BUILTIN_TYPES, RobrayError, RobrayFrame, RobrayGeometry, RobrayScene
from .parser import parse_file, parse_files, parse_string

__all__ = [
    "BUILTIN_TYPES",
    "RobrayError",
    "RobrayFrame",
    "RobrayGeometry",
    "RobrayScene",
    "parse_file",
    "parse_files",
    "parse_string",
]
