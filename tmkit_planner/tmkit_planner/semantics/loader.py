"""Loading a semantics plug-in: the built-in blocks semantics by name, or a user's Python file.

Kept apart from :mod:`tmkit_planner.semantics` (the interface) so that the blocks
semantics, written against that interface, and the loader that picks it do not
import each other.
"""

from __future__ import annotations

import importlib.util
import os

from ..scene import SceneModel
from . import SemanticsPlugin, tmkit_script_import
from .blocks import BlocksSemantics

__all__ = ["load_semantics"]


def load_semantics(spec: str | None, scene: SceneModel) -> SemanticsPlugin:
    """``None``/``"blocks"``: the built-in blocks semantics; otherwise a Python file path."""
    if spec in (None, "", "blocks", "tm-blocks"):
        return BlocksSemantics(scene)
    if not os.path.isfile(spec):
        raise ValueError(f"semantics {spec!r} is neither 'blocks' nor a Python file")
    tmkit = tmkit_script_import(spec)
    if tmkit is not None:
        raise ValueError(
            f"{tmkit}: TMKit's Python 2 runtime (aminopy/tmsmtpy), which cannot run here. For TMKit's "
            "blocks domains the built-in blocks semantics stands in (the default, or --semantics blocks; "
            "`tmkit tmsmt` picks it by itself); other scripts need porting to tmkit_planner.semantics "
            "(README: Coming from TMKit)"
        )
    mod_spec = importlib.util.spec_from_file_location(f"tmkit_user_semantics_{abs(hash(spec))}", spec)
    if mod_spec is None or mod_spec.loader is None:
        raise ValueError(f"{spec}: cannot load as a Python module")
    module = importlib.util.module_from_spec(mod_spec)
    try:
        mod_spec.loader.exec_module(module)
    except Exception as e:
        raise ValueError(f"{spec}: error while loading the semantics: {type(e).__name__}: {e}") from e
    if hasattr(module, "make_semantics"):
        sem = module.make_semantics(scene)
    elif hasattr(module, "SEMANTICS"):
        sem = module.SEMANTICS
    else:
        raise ValueError(f"{spec}: defines neither make_semantics(scene) nor SEMANTICS")
    missing = [m for m in ("name", "domain_text", "objects", "initial_state", "refine") if not hasattr(sem, m)]
    if missing:
        raise ValueError(f"{spec}: the semantics object lacks {', '.join(missing)}")
    return sem
