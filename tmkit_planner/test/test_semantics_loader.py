"""load_semantics: the built-in blocks semantics by name, a user's Python file, and clear errors."""

from pathlib import Path

import pytest

from tmkit_planner.scene import load_scene
from tmkit_planner.semantics import tmkit_script_import
from tmkit_planner.semantics.blocks import BlocksSemantics
from tmkit_planner.semantics.loader import load_semantics

SWEEP = Path(__file__).parent / "data" / "semantics" / "sweep.py"


@pytest.fixture(scope="module")
def panda():
    return load_scene("panda_blocks")


@pytest.mark.parametrize("spec", [None, "", "blocks", "tm-blocks"])
def test_the_blocks_semantics_by_name(panda, spec):
    sem = load_semantics(spec, panda)
    assert type(sem) is BlocksSemantics
    assert sem.scene is panda


def test_a_file_with_make_semantics_is_called_with_the_scene(panda):
    sem = load_semantics(str(SWEEP), panda)
    assert sem.name == "sweep"
    assert sem.start.shape == panda.start_q.shape and sem.start[0] == pytest.approx(-1.4)


def test_a_file_with_a_semantics_object(panda, tmp_path):
    f = tmp_path / "obj.py"
    f.write_text(
        "from tmkit_planner.semantics import Semantics\nclass S(Semantics):\n    name = 'obj'\nSEMANTICS = S()\n"
    )
    assert load_semantics(str(f), panda).name == "obj"


def test_neither_a_name_nor_a_file(panda, tmp_path):
    with pytest.raises(ValueError, match=r"semantics 'no-such' is neither 'blocks' nor a Python file"):
        load_semantics("no-such", panda)
    with pytest.raises(ValueError, match="is neither 'blocks' nor a Python file"):
        load_semantics(str(tmp_path), panda)  # a directory


def test_a_tmkit_python2_script_is_named_with_its_line(panda, tmp_path):
    f = tmp_path / "tm_script.py"
    f.write_text("# a TMKit domain script\n\nimport tmsmtpy\n")
    assert tmkit_script_import(str(f)) == f"{f}:3: imports tmsmtpy"
    with pytest.raises(ValueError, match=r"tm_script\.py:3: imports tmsmtpy: TMKit's Python 2 runtime"):
        load_semantics(str(f), panda)


def test_a_file_that_fails_to_load_names_the_error(panda, tmp_path):
    f = tmp_path / "broken.py"
    f.write_text("raise RuntimeError('no robot here')\n")
    with pytest.raises(ValueError, match=r"broken\.py: error while loading the semantics: RuntimeError: no robot here"):
        load_semantics(str(f), panda)


def test_a_file_without_semantics_or_with_an_incomplete_one(panda, tmp_path):
    none = tmp_path / "none.py"
    none.write_text("x = 1\n")
    with pytest.raises(ValueError, match=r"none\.py: defines neither make_semantics\(scene\) nor SEMANTICS"):
        load_semantics(str(none), panda)
    half = tmp_path / "half.py"
    half.write_text("class S:\n    name = 'half'\nSEMANTICS = S()\n")
    with pytest.raises(
        ValueError, match=r"half\.py: the semantics object lacks domain_text, objects, initial_state, refine"
    ):
        load_semantics(str(half), panda)
