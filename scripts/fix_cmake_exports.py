"""Point the ROS wheels' exported CMake files at this interpreter.

The PyPI ROS 2 wheels were built in a manylinux image; files under
``<venv>/share/*/cmake/`` still name that image's Python include directory and
numpy include directory, and CMake's generate step fails with "includes
non-existent path".  This rewrites those two paths to the ones of the running
interpreter.  It is idempotent: a second run changes nothing.
"""

from __future__ import annotations

import pathlib
import sys
import sysconfig

import numpy

BUILDER_PY_INCLUDE = "/opt/python/cp311-cp311/include/python3.11"
BUILDER_NUMPY_INCLUDE = "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"


def main() -> int:
    prefix = pathlib.Path(sys.prefix)
    share = prefix / "share"
    replacements = {
        BUILDER_NUMPY_INCLUDE: numpy.get_include(),
        BUILDER_PY_INCLUDE: sysconfig.get_paths()["include"],
    }
    changed = 0
    for path in share.glob("*/cmake/**/*"):
        if not path.is_file() or path.suffix not in {".cmake", ".txt", ""}:
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue
        new = text
        for old, repl in replacements.items():  # numpy first: it contains the other
            new = new.replace(old, repl)
        if new != text:
            path.write_text(new, encoding="utf-8")
            changed += 1
    print(f"cmake exports: {changed} file(s) rewritten under {share}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
