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
their frame's origin (they extend along +z); :mod:`tmkit_planner.scene`
converts them to this project's centred geometry.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = [
    "BUILTIN_TYPES",
    "RobrayError",
    "RobrayFrame",
    "RobrayGeometry",
    "RobrayScene",
    "parse_file",
    "parse_string",
]

#: ``isa`` names that need no ``class``: this project's frame types.
BUILTIN_TYPES = frozenset({"surface", "moveable", "stackable"})


class RobrayError(ValueError):
    """A located problem in a robray file: ``FILE:LINE:COL: message``."""

    def __init__(self, filename: str, line: int, column: int, message: str):
        self.filename = filename
        self.line = line
        self.column = column
        self.message = message
        super().__init__(f"{filename}:{line}:{column}: {message}")


@dataclass(frozen=True)
class Loc:
    filename: str
    line: int
    column: int

    def err(self, message: str) -> RobrayError:
        return RobrayError(self.filename, self.line, self.column, message)

    def __str__(self) -> str:
        return f"{self.filename}:{self.line}:{self.column}"


@dataclass(frozen=True)
class RobrayGeometry:
    """One geometry of a frame, attributes resolved through its classes."""

    shape: str  # box | sphere | cylinder | mesh
    dimension: tuple[float, ...] | None
    radius: float | None
    height: float | None
    mesh: str | None  # resolved absolute path for meshes
    scale: float
    color: tuple[float, float, float] | None
    alpha: float
    types: frozenset[str]
    collision: bool
    loc: Loc


@dataclass(frozen=True)
class RobrayFrame:
    """A fixed frame: its parent (None: world) and pose in it."""

    name: str
    parent: str | None
    translation: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]  # amino's order: x, y, z, w
    geometry: tuple[RobrayGeometry, ...]
    types: frozenset[str]
    loc: Loc


@dataclass
class RobrayScene:
    """The frames (in file order) and allowed-collision pairs of robray files."""

    frames: dict[str, RobrayFrame] = field(default_factory=dict)
    allowed_collisions: list[tuple[str, str, Loc]] = field(default_factory=list)
    files: list[str] = field(default_factory=list)


# --------------------------------------------------------------------------- lexer

_TOKEN_RE = re.compile(
    r"""
    (?P<ws>[ \t\r\f\v]+)
  | (?P<nl>\n)
  | (?P<bcomment>/\*)
  | (?P<lcomment>(?:\#|//)[^\n]*)
  | (?P<string>"[^"\n]*")
  | (?P<number>(?:\d+\.\d*|\.\d+)(?:[eEdDsS][-+]?\d+)?|\d+(?:[eEdDsS][-+]?\d+)?)
  | (?P<pi>π)
  | (?P<ident>[A-Za-z][A-Za-z0-9_\-]*)
  | (?P<op>\*\*|[-+*/^])
  | (?P<punct>[{}()\[\],;])
    """,
    re.VERBOSE,
)

_KEYWORDS = {"frame", "object", "geometry", "class", "include", "allow_collision", "def"}


@dataclass(frozen=True)
class Tok:
    kind: str  # string number ident keyword op punct eof
    text: str
    loc: Loc
    value: Any = None


def tokenize(text: str, filename: str) -> list[Tok]:
    toks: list[Tok] = []
    pos, line, line_start = 0, 1, 0
    n = len(text)
    while pos < n:
        m = _TOKEN_RE.match(text, pos)
        col = pos - line_start + 1
        loc = Loc(filename, line, col)
        if m is None:
            raise loc.err(f"unexpected character {text[pos]!r}")
        kind = m.lastgroup
        s = m.group()
        if kind == "nl":
            line += 1
            line_start = m.end()
        elif kind == "bcomment":
            end = text.find("*/", m.end())
            if end < 0:
                raise loc.err("block comment '/*' is never closed with '*/'")
            body = text[pos : end + 2]
            nls = body.count("\n")
            if nls:
                line += nls
                line_start = pos + body.rfind("\n") + 1
            pos = end + 2
            continue
        elif kind in ("ws", "lcomment"):
            pass
        elif kind == "string":
            toks.append(Tok("string", s, loc, s[1:-1]))
        elif kind == "number":
            toks.append(Tok("number", s, loc, float(re.sub(r"[dDsS]", "e", s))))
        elif kind == "pi":
            toks.append(Tok("number", s, loc, math.pi))
        elif kind == "ident":
            if s in _KEYWORDS:
                toks.append(Tok("keyword", s, loc))
            elif s == "pi":
                toks.append(Tok("number", s, loc, math.pi))
            elif s == "deg":
                toks.append(Tok("number", s, loc, math.pi / 180.0))
            else:
                toks.append(Tok("ident", s, loc))
        elif kind == "op":
            toks.append(Tok("op", "^" if s == "**" else s, loc))
        else:
            toks.append(Tok("punct", s, loc))
        pos = m.end()
    toks.append(Tok("eof", "", Loc(filename, line, n - line_start + 1)))
    return toks


# --------------------------------------------------------------------------- values


@dataclass(frozen=True)
class _Sym:
    """A bare identifier used as a value (``shape box``, ``parent table``)."""

    name: str


@dataclass
class _Prop:
    key: str
    value: Any  # float | str | _Sym | tuple[float, ...]
    loc: Loc


@dataclass
class _Class:
    props: dict[str, _Prop]  # resolved: own over classes
    types: frozenset[str]


# --------------------------------------------------------------------------- parser


_FRAME_KEYS = {"parent", "translation", "quaternion", "rpy", "type", "axis", "offset", "variable", "isa"}
_GEOM_KEYS = {
    "shape",
    "mesh",
    "dimension",
    "radius",
    "height",
    "color",
    "alpha",
    "scale",
    "isa",
    "visual",
    "collision",
    "no-shadow",
    "specular",
    "delta",
    "thickness",
    "start_radius",
    "end_radius",
}
_CLASS_KEYS = _GEOM_KEYS | _FRAME_KEYS


class _Parser:
    def __init__(self, scene: RobrayScene, defs: dict[str, float], classes: dict[str, _Class], stack: list[str]):
        self.scene = scene
        self.defs = defs
        self.classes = classes
        self.stack = stack
        self.toks: list[Tok] = []
        self.i = 0

    # -- tokens
    def peek(self) -> Tok:
        return self.toks[self.i]

    def next(self) -> Tok:
        t = self.toks[self.i]
        if t.kind != "eof":
            self.i += 1
        return t

    def expect(self, kind: str, text: str | None = None, what: str | None = None) -> Tok:
        t = self.next()
        if t.kind != kind or (text is not None and t.text != text):
            want = what or (repr(text) if text else kind)
            got = "end of file" if t.kind == "eof" else repr(t.text)
            raise t.loc.err(f"expected {want}, got {got}")
        return t

    def accept(self, kind: str, text: str) -> bool:
        t = self.peek()
        if t.kind == kind and t.text == text:
            self.i += 1
            return True
        return False

    # -- files
    def run_file(self, path: Path, loc: Loc | None) -> None:
        shown = os.fspath(path)
        try:
            real = str(path.resolve())
        except OSError:
            real = shown
        if real in self.stack:
            chain = " -> ".join([*self.stack[self.stack.index(real) :], real])
            raise (loc or Loc(shown, 1, 1)).err(f"include cycle: {chain}")
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            if loc is None:
                raise RobrayError(shown, 1, 1, "no such file") from None
            raise loc.err(f"included file not found: {shown}") from None
        except (OSError, UnicodeDecodeError) as e:
            raise (loc or Loc(shown, 1, 1)).err(f"cannot read {shown}: {e}") from None
        self.scene.files.append(shown)
        sub = _Parser(self.scene, self.defs, self.classes, [*self.stack, real])
        sub.base = path.parent  # type: ignore[attr-defined]
        sub.toks = tokenize(text, shown)
        sub.statements()

    def statements(self) -> None:
        while True:
            t = self.next()
            if t.kind == "eof":
                return
            if t.kind == "keyword" and t.text == "include":
                f = self.expect("string", what="a file name in double quotes after 'include'")
                self.accept("punct", ";")
                p = Path(f.value)
                if not p.is_absolute():
                    p = self.base / p  # type: ignore[attr-defined]
                self.run_file(p, f.loc)
            elif t.kind == "keyword" and t.text == "def":
                name = self.expect("ident", what="a name after 'def'")
                v = self.expr()  # a later def of the same name shadows the earlier one, as in amino
                self.expect("punct", ";", "';' after the definition")
                self.defs[name.text] = v
            elif t.kind == "keyword" and t.text == "class":
                self.class_stmt()
            elif t.kind == "keyword" and t.text in ("frame", "object"):
                self.frame_stmt(None)
            elif t.kind == "keyword" and t.text == "allow_collision":
                a = self.name_tok("a frame name after 'allow_collision'")
                b = self.name_tok("a second frame name after 'allow_collision'")
                self.expect("punct", ";", "';' after allow_collision")
                self.scene.allowed_collisions.append(
                    (a.value if a.kind == "string" else a.text, b.value if b.kind == "string" else b.text, a.loc)
                )
            else:
                got = "end of file" if t.kind == "eof" else repr(t.text)
                raise t.loc.err(f"expected a statement (include, def, class, frame, allow_collision), got {got}")

    def name_tok(self, what: str) -> Tok:
        t = self.next()
        if t.kind not in ("ident", "string"):
            raise t.loc.err(
                f"expected {what}, got {t.text!r}" if t.kind != "eof" else f"expected {what}, got end of file"
            )
        return t

    # -- expressions (precedence climbing)
    _PREC = {"+": 1, "-": 1, "*": 2, "/": 2, "^": 3}

    def expr(self, min_prec: int = 1) -> float:
        lhs = self.unary()
        while True:
            t = self.peek()
            if t.kind != "op" or self._PREC[t.text] < min_prec:
                return lhs
            op = self.next()
            prec = self._PREC[op.text]
            rhs = self.expr(prec if op.text == "^" else prec + 1)
            lhs = self.apply(op, lhs, rhs)

    def apply(self, op: Tok, a: float, b: float) -> float:
        if op.text == "+":
            return a + b
        if op.text == "-":
            return a - b
        if op.text == "*":
            return a * b
        if op.text == "/":
            if b == 0:
                raise op.loc.err("division by zero")
            return a / b
        try:
            return float(a**b)
        except (OverflowError, ZeroDivisionError, TypeError) as e:
            raise op.loc.err(f"cannot compute {a} ^ {b}: {e}") from None

    def unary(self) -> float:
        t = self.next()
        if t.kind == "op" and t.text in "-+":
            v = self.unary_pow()
            return -v if t.text == "-" else v
        self.i -= 1
        return self.unary_pow()

    def unary_pow(self) -> float:
        base = self.atom()
        if self.peek().kind == "op" and self.peek().text == "^":
            self.next()
            exp = self.unary()
            try:
                return float(base**exp)
            except (OverflowError, ZeroDivisionError) as e:
                raise self.peek().loc.err(f"cannot compute {base} ^ {exp}: {e}") from None
        return base

    def atom(self) -> float:
        t = self.next()
        if t.kind == "number":
            return t.value
        if t.kind == "ident":
            if t.text not in self.defs:
                known = ", ".join(sorted(self.defs)) or "none"
                raise t.loc.err(
                    f"undefined name '{t.text}' in an expression (defined so far: {known}; built-in: pi, deg)"
                )
            return self.defs[t.text]
        if t.kind == "punct" and t.text == "(":
            v = self.expr()
            self.expect("punct", ")", "')'")
            return v
        got = "end of file" if t.kind == "eof" else repr(t.text)
        raise t.loc.err(f"expected a number, a defined name or '(', got {got}")

    def value(self) -> Any:
        """An attribute value: ``[e, ...]``, a string, a bare name, or an expression."""
        t = self.peek()
        if t.kind == "punct" and t.text == "[":
            self.next()
            items: list[float] = []
            if not self.accept("punct", "]"):
                while True:
                    items.append(self.expr())
                    if self.accept("punct", "]"):
                        break
                    self.expect("punct", ",", "',' or ']' in the array")
            return tuple(items)
        if t.kind == "string":
            self.next()
            return t.value
        if t.kind == "ident" and t.text not in self.defs:
            nxt = self.toks[self.i + 1]
            if nxt.kind == "punct" and nxt.text == ";":
                self.next()
                return _Sym(t.text)
        return self.expr()

    # -- blocks
    def props_block(self, allowed: set[str], what: str, nested=None) -> tuple[list[_Prop], list[tuple[str, Loc]]]:
        """``{ KEY VALUE; ... }`` -> (props, isa list); ``nested(keyword_token)`` parses inner blocks."""
        self.expect("punct", "{", f"'{{' to open {what}")
        props: list[_Prop] = []
        isas: list[tuple[str, Loc]] = []
        while True:
            t = self.next()
            if t.kind == "punct" and t.text == "}":
                return props, isas
            if t.kind == "keyword" and t.text in ("geometry", "frame", "object"):
                if nested is None:
                    raise t.loc.err(f"{what} cannot contain a '{t.text}' block")
                nested(t)
                continue
            if t.kind != "ident":
                got = "end of file" if t.kind == "eof" else repr(t.text)
                raise t.loc.err(f"expected an attribute name or '}}' in {what}, got {got}")
            if t.text not in allowed:
                raise t.loc.err(
                    f"unknown attribute '{t.text}' in {what}; expected one of: {', '.join(sorted(allowed))}"
                )
            if t.text == "isa":
                n = self.name_tok("a class name after 'isa'")
                self.expect("punct", ";", "';' after the class name")
                isas.append((n.value if n.kind == "string" else n.text, n.loc))
                continue
            v = self.value()
            self.expect("punct", ";", f"';' after the value of '{t.text}'")
            props.append(_Prop(t.text, v, t.loc))

    def resolve(self, props: list[_Prop], isas: list[tuple[str, Loc]]) -> tuple[dict[str, _Prop], frozenset[str]]:
        merged: dict[str, _Prop] = {}
        types: set[str] = set()
        for name, loc in isas:  # later isa overrides earlier
            if name in self.classes:
                c = self.classes[name]
                merged.update(c.props)
                types |= c.types
            elif name not in BUILTIN_TYPES:
                known = ", ".join(sorted(self.classes)) or "none"
                raise loc.err(
                    f"unknown class '{name}' (classes so far: {known}; built-in types: {', '.join(sorted(BUILTIN_TYPES))})"
                )
            types.add(name)
        for p in props:  # own attributes win
            merged[p.key] = p
        return merged, frozenset(types)

    def class_stmt(self) -> None:
        n = self.name_tok("a class name after 'class'")
        name = n.value if n.kind == "string" else n.text
        if name in self.classes:
            raise n.loc.err(f"class '{name}' is defined twice")
        props, isas = self.props_block(_CLASS_KEYS, f"class '{name}'")
        merged, types = self.resolve(props, isas)
        self.classes[name] = _Class(merged, types)

    def frame_stmt(self, enclosing: str | None) -> None:
        n = self.name_tok("a frame name")
        name = n.value if n.kind == "string" else n.text
        what = f"frame '{name}'"
        geoms: list[RobrayGeometry] = []

        def nested(kw: Tok) -> None:
            if kw.text == "geometry":
                gp, gi = self.props_block(_GEOM_KEYS, f"the geometry of {what}")
                geoms.append(self.geometry(gp, gi, kw.loc, what))
            else:
                self.frame_stmt(name)

        props, isas = self.props_block(_FRAME_KEYS, what, nested)
        merged, ftypes = self.resolve(props, isas)
        for key in ("type",):
            if key in merged:
                v = merged[key].value
                if not (isinstance(v, _Sym) and v.name == "fixed"):
                    raise merged[key].loc.err(
                        f"{what}: joint frames (type {v.name if isinstance(v, _Sym) else v}) are not supported; "
                        "robot joints come from the URDF"
                    )
        parent = enclosing
        if "parent" in merged:
            if enclosing is not None:
                raise merged["parent"].loc.err(
                    f"{what} is nested in frame '{enclosing}' and cannot name another parent"
                )
            pv = merged["parent"].value
            if not isinstance(pv, (_Sym, str)):
                raise merged["parent"].loc.err(f"{what}: parent must be a frame name, got {pv!r}")
            parent = pv.name if isinstance(pv, _Sym) else pv
        t = self._vec(merged, "translation", 3, what) or (0.0, 0.0, 0.0)
        quat = self._vec(merged, "quaternion", 4, what)
        rpy = self._vec(merged, "rpy", 3, what)
        if quat is not None and rpy is not None:
            # amino takes the quaternion when both are given; say so rather than guess
            raise merged["rpy"].loc.err(f"{what} gives both quaternion and rpy; give one")
        if quat is not None:
            norm = math.sqrt(sum(v * v for v in quat))
            if abs(norm - 1.0) > 1e-3:
                raise merged["quaternion"].loc.err(
                    f"{what}: quaternion [x, y, z, w] must have unit norm, got norm {norm:.6g}"
                )
            q = tuple(v / norm for v in quat)
        elif rpy is not None:
            q = _rpy_to_quat(*rpy)
        else:
            q = (0.0, 0.0, 0.0, 1.0)
        types = set(ftypes)
        for g in geoms:
            types |= g.types
        if name in self.scene.frames:
            raise n.loc.err(f"frame '{name}' is defined twice (first at {self.scene.frames[name].loc})")
        self.scene.frames[name] = RobrayFrame(
            name=name,
            parent=parent,
            translation=t,  # type: ignore[arg-type]
            quaternion=q,  # type: ignore[arg-type]
            geometry=tuple(geoms),
            types=frozenset(types),
            loc=n.loc,
        )

    def _vec(self, merged: dict[str, _Prop], key: str, n: int, what: str) -> tuple[float, ...] | None:
        if key not in merged:
            return None
        v = merged[key].value
        if not isinstance(v, tuple) or len(v) != n:
            raise merged[key].loc.err(f"{what}: {key} needs an array of {n} numbers, got {_show(v)}")
        if not all(math.isfinite(x) for x in v):
            raise merged[key].loc.err(f"{what}: {key} must be finite, got {_show(v)}")
        return v

    def geometry(self, props: list[_Prop], isas: list[tuple[str, Loc]], loc: Loc, what: str) -> RobrayGeometry:
        merged, types = self.resolve(props, isas)
        gw = f"the geometry of {what}"

        def num(key: str, positive: bool = True) -> float | None:
            if key not in merged:
                return None
            v = merged[key].value
            if not isinstance(v, float) or not math.isfinite(v) or (positive and v <= 0):
                raise merged[key].loc.err(
                    f"{gw}: {key} needs a {'positive ' if positive else ''}number, got {_show(v)}"
                )
            return v

        mesh = None
        if "mesh" in merged:
            mv = merged["mesh"].value
            if not isinstance(mv, str):
                raise merged["mesh"].loc.err(f"{gw}: mesh needs a file name in double quotes, got {_show(mv)}")
            mp = Path(os.path.expanduser(mv))
            if not mp.is_absolute() and not mv.startswith("package://"):
                mp = self.base / mp  # type: ignore[attr-defined]
            mesh = str(mp) if not mv.startswith("package://") else mv
        if "shape" in merged:
            sv = merged["shape"].value
            shape = sv.name if isinstance(sv, _Sym) else sv
            if shape not in ("box", "sphere", "cylinder"):
                raise merged["shape"].loc.err(
                    f"{gw}: shape '{shape}' is not supported; use box, sphere, cylinder or mesh \"FILE\""
                )
        elif mesh is not None:
            shape = "mesh"
        else:
            raise loc.err(f"{gw} has no shape and no mesh (give 'shape box;' or similar, directly or through a class)")
        dim = None
        if shape == "box":
            if "dimension" not in merged:
                raise loc.err(f"{gw}: a box needs 'dimension [x, y, z];'")
            d = merged["dimension"].value
            if not isinstance(d, tuple) or len(d) != 3 or not all(math.isfinite(x) and x > 0 for x in d):
                raise merged["dimension"].loc.err(f"{gw}: box dimension needs 3 positive numbers, got {_show(d)}")
            dim = d
        radius = num("radius")
        height = num("height")
        if shape in ("sphere", "cylinder") and radius is None:
            raise loc.err(f"{gw}: a {shape} needs 'radius R;'")
        if shape == "cylinder" and height is None:
            raise loc.err(f"{gw}: a cylinder needs 'height H;'")
        color = None
        if "color" in merged:
            c = merged["color"].value
            if not isinstance(c, tuple) or len(c) != 3 or not all(0.0 <= x <= 1.0 for x in c):
                raise merged["color"].loc.err(f"{gw}: color needs [r, g, b] in 0..1, got {_show(c)}")
            color = c
        alpha = 1.0
        if "alpha" in merged:
            a = merged["alpha"].value
            if not isinstance(a, float) or not 0.0 <= a <= 1.0:
                raise merged["alpha"].loc.err(f"{gw}: alpha needs a number in 0..1, got {_show(a)}")
            alpha = a
        scale = num("scale") or 1.0
        collision = True
        if "collision" in merged:
            cv = merged["collision"].value
            collision = not (isinstance(cv, float) and cv == 0.0)
        return RobrayGeometry(
            shape=shape,
            dimension=dim,
            radius=radius,
            height=height,
            mesh=mesh,
            scale=scale,
            color=color,  # type: ignore[arg-type]
            alpha=alpha,
            types=types,
            collision=collision,
            loc=loc,
        )


def _show(v: Any) -> str:
    if isinstance(v, _Sym):
        return v.name
    if isinstance(v, tuple):
        return "[" + ", ".join(f"{x:g}" for x in v) + "]"
    if isinstance(v, float):
        return f"{v:g}"
    return repr(v)


def _rpy_to_quat(r: float, p: float, y: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of R = Rz(y) Ry(p) Rx(r) (roll, pitch, yaw about fixed axes)."""
    cr, sr = math.cos(r / 2), math.sin(r / 2)
    cp, sp = math.cos(p / 2), math.sin(p / 2)
    cy, sy = math.cos(y / 2), math.sin(y / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


# --------------------------------------------------------------------------- API


def parse_files(paths: list[str | os.PathLike[str]], scene: RobrayScene | None = None) -> RobrayScene:
    """Parse robray files in order into one scene (definitions and classes carry over)."""
    scene = scene if scene is not None else RobrayScene()
    defs: dict[str, float] = {}
    classes: dict[str, _Class] = {}
    for p in paths:
        _Parser(scene, defs, classes, []).run_file(Path(os.fspath(p)), None)
    return scene


def parse_file(path: str | os.PathLike[str]) -> RobrayScene:
    """Parse one robray file (and what it includes)."""
    return parse_files([path])


def parse_string(text: str, filename: str = "<robray>", base_dir: str | os.PathLike[str] | None = None) -> RobrayScene:
    """Parse robray text; includes are relative to ``base_dir`` (default: the working directory)."""
    scene = RobrayScene()
    parser = _Parser(scene, {}, {}, [])
    parser.base = Path(base_dir) if base_dir is not None else Path.cwd()  # type: ignore[attr-defined]
    parser.toks = tokenize(text, filename)
    parser.statements()
    return scene
