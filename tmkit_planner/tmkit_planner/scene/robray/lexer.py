"""The robray tokenizer: numbers (amino's exponent letters too), names, strings, comments."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

from .nodes import Loc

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
