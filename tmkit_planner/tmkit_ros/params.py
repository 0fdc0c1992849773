"""Node parameters: one descriptor table per node, declared in one call.

Every tmkit node lists its parameters as a table of :class:`Param` (name, default,
description, why it is read-only, range) and declares them with
``values = declare(node, TABLE)``.  The type of a parameter is its default's
(``bool``, ``int``, ``float``, ``str`` or a tuple of strings); defaults come from
``tmkit_planner.defaults`` and the executor's settings, not from literals in the nodes.

:func:`declare`

* appends the reason a parameter is read-only to its description and marks it
  read-only (it then refuses any change at run time, from any peer);
* sets its inclusive range (``fp`` for floats, ``ir`` for integers);
* accepts an integer where a float is declared (``-p rate:=250``), both as a
  ``--ros-args`` override and in a later ``set_parameters`` call.

The :class:`Values` it returns reads each parameter as an attribute of its type, as it
is now (``values.rate`` after a ``set_parameters`` call is the new rate).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from tmkit_planner import defaults

__all__ = ["AT_START", "SAFETY", "SCENE", "Param", "Values", "declare"]

#: The read-only reason of a parameter read once when the node starts.
AT_START = "read at start"
#: The read-only reason of a safety setting.
SAFETY = "a safety setting, fixed for the node's life"

_TYPES = (bool, int, float, str, tuple)
_TYPE_NAMES = {bool: "bool", int: "int", float: "float", str: "string", tuple: "string[]"}


@dataclass(frozen=True)
class Param:
    """One node parameter: its name, default (whose type is the parameter's), description,
    the reason it is read-only (None: it may change at run time), an inclusive range
    (``fp`` for a float, ``ir`` for an integer) and rclpy's free-text ``constraints``."""

    name: str
    default: bool | int | float | str | tuple[str, ...]
    description: str
    read_only: str | None = None
    fp: tuple[float, float] | None = None
    ir: tuple[int, int] | None = None
    constraints: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.default, _TYPES):
            raise TypeError(f"parameter {self.name}: default {self.default!r} is not a bool, int, float, str or tuple")
        if isinstance(self.default, tuple) and not (self.default and all(isinstance(x, str) for x in self.default)):
            raise TypeError(f"parameter {self.name}: a tuple default must hold at least one string")
        if self.fp is not None and self.type is not float:
            raise TypeError(f"parameter {self.name}: a float range on a {self.type_name} parameter")
        if self.ir is not None and self.type is not int:
            raise TypeError(f"parameter {self.name}: an integer range on a {self.type_name} parameter")

    @property
    def type(self) -> type:
        """``bool``, ``int``, ``float``, ``str`` or ``tuple`` (of strings)."""
        return type(self.default)

    @property
    def type_name(self) -> str:
        """The type as the parameter reference names it: bool, int, float, string, string[]."""
        return _TYPE_NAMES[self.type]

    def descriptor(self) -> ParameterDescriptor:
        text = self.description if self.read_only is None else f"{self.description} Read-only ({self.read_only})."
        d = ParameterDescriptor(
            description=text, read_only=self.read_only is not None, additional_constraints=self.constraints
        )
        if self.fp is not None:
            d.floating_point_range = [FloatingPointRange(from_value=float(self.fp[0]), to_value=float(self.fp[1]))]
        if self.ir is not None:
            d.integer_range = [IntegerRange(from_value=int(self.ir[0]), to_value=int(self.ir[1]), step=1)]
        return d

    def typed(self, value: Any) -> Any:
        """``value`` as this parameter's type."""
        if self.type is tuple:
            return tuple(str(x) for x in value)
        return self.type(value)


#: The scene of the executor, the monitor and the simulated robot.
SCENE = Param("scene", defaults.SCENE, "Bundled scene name or scene YAML path.", AT_START)


class Values:
    """The parameters of one table on a node, each read as an attribute of its type, as it is now."""

    def __init__(self, node: Node, table: Iterable[Param]):
        self._node = node
        self._params = {p.name: p for p in table}

    def __getattr__(self, name: str) -> Any:
        params = self.__dict__.get("_params", {})
        if name not in params:
            raise AttributeError(f"no parameter {name!r} in this table")
        return self.get(name)

    def get(self, name: str) -> Any:
        """The value of parameter ``name`` now, as its type."""
        return self._params[name].typed(self._node.get_parameter(name).value)

    def of(self, names: Sequence[str]) -> dict[str, Any]:
        """``{name: value}`` of ``names``, as they are now."""
        return {n: self.get(n) for n in names}

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self._params)


def _float_names(node: Node) -> set[str]:
    """The float parameters of ``node``; the first call installs the int -> float coercion."""
    names = getattr(node, "_tmkit_float_params", None)
    if names is None:
        names = set()
        node._tmkit_float_params = names  # type: ignore[attr-defined]

        def coerce(params: list[Parameter]) -> list[Parameter]:
            out = []
            for p in params:
                if p.name in names and p.type_ == Parameter.Type.INTEGER:
                    p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
                out.append(p)
            return out

        node.add_pre_set_parameters_callback(coerce)
    return names


def declare(node: Node, table: Iterable[Param]) -> Values:
    """Declare every parameter of ``table`` on ``node``; the :class:`Values` read them.

    Raises ValueError for a name that appears twice in the table; rclpy's own errors
    (a value of the wrong type, out of range) name the parameter."""
    table = list(table)
    seen: set[str] = set()
    for p in table:
        if p.name in seen:
            raise ValueError(f"parameter {p.name} is declared twice")
        seen.add(p.name)
    for p in table:
        default = list(p.default) if isinstance(p.default, tuple) else p.default
        if isinstance(default, float):
            _float_names(node).add(p.name)
            ov = node._parameter_overrides.get(p.name)
            if ov is not None and ov.type_ == Parameter.Type.INTEGER:
                node._parameter_overrides[p.name] = Parameter(p.name, Parameter.Type.DOUBLE, float(ov.value))
        node.declare_parameter(p.name, default, p.descriptor())
    return Values(node, table)
