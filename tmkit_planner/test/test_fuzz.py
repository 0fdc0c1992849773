"""A bounded fuzz campaign of the plan-file parser and the scene loader, fixed seeds.

``make fuzz`` runs the same campaigns for minutes with a fresh seed.
"""

import pytest

from tmkit_planner.bench import fuzz


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_plan_file_fuzz_finds_no_defect(seed):
    camp = fuzz.fuzz_planfile(seed=seed, cases=1500)
    assert camp.counts["defect"] == 0, camp.defects
    # the campaign exercises both outcomes
    assert camp.counts["ok"] > 100 and camp.counts["rejected"] > 100


@pytest.mark.slow
def test_scene_fuzz_finds_no_defect():
    camp = fuzz.fuzz_scene(seed=0, cases=300, build_every=30)
    assert camp.counts["defect"] == 0, camp.defects
    assert camp.counts["ok"] > 10 and camp.counts["rejected"] > 100


def test_the_campaign_reports_a_defect_when_there_is_one(monkeypatch):
    from tmkit_planner import planfile as pf

    def broken(text, filename="<string>"):
        raise KeyError("boom")

    camp = fuzz.Campaign("planfile")
    monkeypatch.setattr(pf.Parser, "parse", lambda self, text: broken(text))
    fuzz.check_planfile_case("a x\n", camp)
    assert camp.counts["defect"] == 1 and "KeyError" in camp.defects[0][1]
