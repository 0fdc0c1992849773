"""Where scene files, robots and meshes are found: bundled scenes, example-robot-data, ``package://``."""

from __future__ import annotations

import contextlib
import importlib.util
import os
import site
import sys
import sysconfig
from pathlib import Path

from .errors import FileRefused, SceneError

#: Short forms ``example-robot-data:NAME`` -> (URDF, SRDF) relative to
#: ``<share>/example-robot-data/robots``.
EXAMPLE_ROBOT_DATA_ROBOTS: dict[str, tuple[str, str | None]] = {
    "panda": ("panda_description/urdf/panda.urdf", "panda_description/srdf/panda.srdf"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "ur_description/srdf/ur5.srdf"),
    "kinova": ("kinova_description/robots/kinova.urdf", "kinova_description/srdf/kinova.srdf"),
    "ur5_limited": (
        "ur_description/urdf/ur5_joint_limited_robot.urdf",
        "ur_description/srdf/ur5.srdf",
    ),
}

ERD_PREFIX = "example-robot-data:"
_SCENES_DIR = Path(__file__).resolve().parent.parent / "scenes"


def example_robot_data_share() -> Path:
    """The ``share`` directory holding ``example-robot-data`` (the cmeel prefix).

    Searched in the interpreter's site-packages directories; raises
    ``FileNotFoundError`` when example-robot-data is not installed.
    """
    candidates: list[str] = []
    for key in ("purelib", "platlib"):
        p = sysconfig.get_paths().get(key)
        if p:
            candidates.append(p)
    with contextlib.suppress(AttributeError):  # a virtualenv without site.getsitepackages
        candidates.extend(site.getsitepackages())
    spec = importlib.util.find_spec("pinocchio")
    if spec is not None and spec.origin:
        candidates.append(str(Path(spec.origin).resolve().parents[1]))
    candidates.extend(p for p in sys.path if p)
    for c in candidates:
        share = Path(c) / "cmeel.prefix" / "share"
        if (share / "example-robot-data" / "robots").is_dir():
            return share
    raise FileNotFoundError(
        "example-robot-data is not installed (no cmeel.prefix/share/example-robot-data "
        "in site-packages); install the 'example-robot-data' package"
    )


def package_dirs() -> list[str]:
    """Directories searched for ``package://NAME/...`` URIs.

    The example-robot-data share directory (when installed), then the ``share``
    directory of every prefix on ``AMENT_PREFIX_PATH`` and every entry of
    ``ROS_PACKAGE_PATH``.
    """
    dirs: list[str] = []
    with contextlib.suppress(FileNotFoundError):
        dirs.append(str(example_robot_data_share()))
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            dirs.append(os.path.join(prefix, "share"))
    for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        if p:
            dirs.append(p)
    return dirs


def resolve_uri(uri: str, base_dir: Path, allow=None) -> Path | None:
    """File path of a plain path (relative to ``base_dir``) or ``package://`` URI.

    ``allow(path) -> bool``, when given, is asked before anything about a path is
    looked at: a plain path it refuses raises :class:`FileRefused`; package
    directories it refuses are skipped, so "not found" says nothing about them.
    """
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        for d in package_dirs():
            p = Path(d) / rest
            if allow is not None and not allow(p):
                continue
            if p.exists():
                return p
        return None
    if uri.startswith("file://"):
        uri = uri[len("file://") :]
    p = Path(os.path.expanduser(uri)) if allow is None else Path(uri)
    if not p.is_absolute():
        p = base_dir / p
    if allow is not None and not allow(p):
        raise FileRefused(uri)
    return p if p.exists() else None


def bundled_scenes() -> list[str]:
    """Names of the scenes shipped in ``tmkit_planner/scenes``."""
    return sorted(p.stem for p in _SCENES_DIR.glob("*.yaml"))


def resolve_scene(name_or_path: str | os.PathLike[str]) -> Path:
    """The scene file for a bundled scene name (``panda_blocks``) or a path.

    A string naming an existing file is that file; otherwise a bundled scene of
    that name (with or without ``.yaml``).  Raises :class:`SceneError`.
    """
    s = os.fspath(name_or_path)
    p = Path(s)
    if p.is_file():
        return p
    stem = s[:-5] if s.endswith(".yaml") else s
    if os.sep not in stem and "/" not in stem:
        bundled = _SCENES_DIR / f"{stem}.yaml"
        if bundled.is_file():
            return bundled
    raise SceneError(
        s,
        "",
        f"no such scene file, and no bundled scene of that name (bundled: {', '.join(bundled_scenes())})",
    )


def resolve_urdf(uri: str, base_dir: Path | None = None) -> Path:
    """File of a URDF path or ``package://PKG/...`` URI.

    ``package://`` is searched in :func:`package_dirs` (example-robot-data's
    share, the ament index, ``ROS_PACKAGE_PATH``) and in example-robot-data's
    ``robots`` directory (``package://baxter_description/urdf/baxter.urdf``).
    Raises :class:`SceneError` naming the places searched.
    """
    base = base_dir if base_dir is not None else Path.cwd()
    found = resolve_uri(uri, base)
    if found is None and uri.startswith("package://"):
        try:
            robots = example_robot_data_share() / "example-robot-data" / "robots"
            p = robots / uri[len("package://") :]
            found = p if p.exists() else None
        except FileNotFoundError:
            pass
    if found is None or not found.is_file():
        where = ", ".join(package_dirs()) or "(no package directories)"
        raise SceneError(
            uri, "", f"URDF file not found (package:// searched in: {where} and example-robot-data's robots/)"
        )
    return found
