"""The robray parser: statements, expressions, classes, includes (every problem located FILE:LINE:COL)."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

from ... import files as _files
from .lexer import Tok, tokenize
from .nodes import BUILTIN_TYPES, Loc, RobrayError, RobrayFrame, RobrayGeometry, RobrayScene
from .values import Class, Prop, Sym, rpy_to_quat, show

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


#: Binary operator precedence (``^`` binds tightest).
_PREC = {"+": 1, "-": 1, "*": 2, "/": 2, "^": 3}


class _Parser:
    def __init__(self, scene: RobrayScene, defs: dict[str, float], classes: dict[str, Class], stack: list[str]):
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
        try:  # a regular file within its size limit (never a FIFO or a device), UTF-8
            text = _files.read_text(path, "robray file")
        except FileNotFoundError:
            if loc is None:
                raise RobrayError(shown, 1, 1, "no such file") from None
            raise loc.err(f"included file not found: {shown}") from None
        except _files.FileRefused as e:
            if e.line:
                raise RobrayError(shown, e.line, e.column, e.reason) from None
            raise (loc or Loc(shown, 1, 1)).err(f"cannot read {shown}: {e.reason}") from None
        except OSError as e:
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

    def expr(self, min_prec: int = 1) -> float:
        lhs = self.unary()
        while True:
            t = self.peek()
            if t.kind != "op" or _PREC[t.text] < min_prec:
                return lhs
            op = self.next()
            prec = _PREC[op.text]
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
                return Sym(t.text)
        return self.expr()

    # -- blocks
    def props_block(self, allowed: set[str], what: str, nested=None) -> tuple[list[Prop], list[tuple[str, Loc]]]:
        """``{ KEY VALUE; ... }`` -> (props, isa list); ``nested(keyword_token)`` parses inner blocks."""
        self.expect("punct", "{", f"'{{' to open {what}")
        props: list[Prop] = []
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
            props.append(Prop(t.text, v, t.loc))

    def resolve(self, props: list[Prop], isas: list[tuple[str, Loc]]) -> tuple[dict[str, Prop], frozenset[str]]:
        merged: dict[str, Prop] = {}
        types: set[str] = set()
        for name, loc in isas:  # later isa overrides earlier
            if name in self.classes:
                c = self.classes[name]
                merged.update(c.props)
                types |= c.types
            elif name not in BUILTIN_TYPES:
                known = ", ".join(sorted(self.classes)) or "none"
                raise loc.err(
                    f"unknown class '{name}' (classes so far: {known}; "
                    f"built-in types: {', '.join(sorted(BUILTIN_TYPES))})"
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
        self.classes[name] = Class(merged, types)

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
                if not (isinstance(v, Sym) and v.name == "fixed"):
                    raise merged[key].loc.err(
                        f"{what}: joint frames (type {v.name if isinstance(v, Sym) else v}) are not supported; "
                        "robot joints come from the URDF"
                    )
        parent = enclosing
        if "parent" in merged:
            if enclosing is not None:
                raise merged["parent"].loc.err(
                    f"{what} is nested in frame '{enclosing}' and cannot name another parent"
                )
            pv = merged["parent"].value
            if not isinstance(pv, (Sym, str)):
                raise merged["parent"].loc.err(f"{what}: parent must be a frame name, got {pv!r}")
            parent = pv.name if isinstance(pv, Sym) else pv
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
            q = rpy_to_quat(*rpy)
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

    def _vec(self, merged: dict[str, Prop], key: str, n: int, what: str) -> tuple[float, ...] | None:
        if key not in merged:
            return None
        v = merged[key].value
        if not isinstance(v, tuple) or len(v) != n:
            raise merged[key].loc.err(f"{what}: {key} needs an array of {n} numbers, got {show(v)}")
        if not all(math.isfinite(x) for x in v):
            raise merged[key].loc.err(f"{what}: {key} must be finite, got {show(v)}")
        return v

    def geometry(self, props: list[Prop], isas: list[tuple[str, Loc]], loc: Loc, what: str) -> RobrayGeometry:
        merged, types = self.resolve(props, isas)
        gw = f"the geometry of {what}"

        def num(key: str, positive: bool = True) -> float | None:
            if key not in merged:
                return None
            v = merged[key].value
            if not isinstance(v, float) or not math.isfinite(v) or (positive and v <= 0):
                raise merged[key].loc.err(f"{gw}: {key} needs a {'positive ' if positive else ''}number, got {show(v)}")
            return v

        mesh = None
        if "mesh" in merged:
            mv = merged["mesh"].value
            if not isinstance(mv, str):
                raise merged["mesh"].loc.err(f"{gw}: mesh needs a file name in double quotes, got {show(mv)}")
            mp = Path(os.path.expanduser(mv))
            if not mp.is_absolute() and not mv.startswith("package://"):
                mp = self.base / mp  # type: ignore[attr-defined]
            mesh = str(mp) if not mv.startswith("package://") else mv
        if "shape" in merged:
            sv = merged["shape"].value
            shape = sv.name if isinstance(sv, Sym) else sv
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
                raise merged["dimension"].loc.err(f"{gw}: box dimension needs 3 positive numbers, got {show(d)}")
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
                raise merged["color"].loc.err(f"{gw}: color needs [r, g, b] in 0..1, got {show(c)}")
            color = c
        alpha = 1.0
        if "alpha" in merged:
            a = merged["alpha"].value
            if not isinstance(a, float) or not 0.0 <= a <= 1.0:
                raise merged["alpha"].loc.err(f"{gw}: alpha needs a number in 0..1, got {show(a)}")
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


# --------------------------------------------------------------------------- API


def parse_files(paths: list[str | os.PathLike[str]], scene: RobrayScene | None = None) -> RobrayScene:
    """Parse robray files in order into one scene (definitions and classes carry over)."""
    scene = scene if scene is not None else RobrayScene()
    defs: dict[str, float] = {}
    classes: dict[str, Class] = {}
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
