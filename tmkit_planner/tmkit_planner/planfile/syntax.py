"""TMKit's plan-file tokens: blanks, names, numbers, the characters a plan file may not hold."""

from __future__ import annotations

import re

BLANKS = " \t"


#: TMKit's number token: ``-?[0-9]+(\.[0-9]*)?(e-?[0-9]+)?``.
TMKIT_NUMBER = re.compile(r"-?[0-9]+(?:\.[0-9]*)?(?:e-?[0-9]+)?")
#: Numbers read here: TMKit's, plus a leading ``+``, ``.5``, ``E`` and ``e+``.
NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
#: TMKit's ``[[:graph:]]+`` (C locale): printable ASCII without the space.
NAME = re.compile(r"[!-~]+")
TOKEN = re.compile(r"[^ \t]+")
#: Control characters (except tab; line feeds never reach a line), the Unicode
#: line and paragraph separators, and lone surrogates (a ``str`` may hold them,
#: UTF-8 text cannot).
BAD_CHAR = re.compile("[\x00-\x08\x0a-\x1f\x7f-\x9f\u2028\u2029\ud800-\udfff]")


def char_name(c: str) -> str:
    return f"U+{ord(c):04X}"
