"""The suites' lod section (comparison.lod_report) end to end on its tiny test study: one row per
coarser level at its switching distance, images written, popping measured, thresholds applied."""

import math

from comparison.lod_report import LOD_STUDIES, LOD_THRESHOLDS, lod_section
from realtime.lod import LodSettings


def test_lod_section_end_to_end(tmp_path):
    res = lod_section(tmp_path, study="test", thresholds={"popping_excess": {"max": -1.0}})
    settings = LodSettings()
    assert [r["level"] for r in res["levels"]] == list(range(1, settings.n_levels))   # the impostor last
    assert [r["impostor"] for r in res["levels"]] == [False] * (len(settings.levels) - 1) + [True]
    assert "impostor_flip_vs_full" in res["metrics"]
    scale = LOD_STUDIES["test"]["display_height"] / 1080.0
    for r in res["levels"]:
        # the tree at its switching distance spans the level's size, just past the fade band
        assert math.isclose(r["size_px"], settings.all_switch_px[r["level"] - 1] * scale * (1 - settings.band) * 0.95)
        assert 0.0 <= r["flip_vs_full"] <= 1.0 and r["relmse_vs_full"] >= 0.0
        assert (tmp_path / "lod" / f"L{r['level']}-reference.png").is_file()
    distances = [r["distance_m"] for r in res["levels"]]
    assert distances == sorted(distances)
    pop = res["popping"]
    assert len(pop["step_flip_lod"]) == len(pop["step_flip_full"]) == pop["frames"] - 1
    # an impossible bound fails, with a one-line reason
    assert not res["passed"] and res["failures"][0].startswith("lod popping_excess")
    assert set(LOD_THRESHOLDS) == set(LOD_STUDIES)
    # the validation report renders the section (a table row per level)
    from comparison.report import render_report

    page = render_report({"suite": "t", "passed": False, "environment": {}, "timings_s": {}, "experiments": {},
                          "lod": res})
    assert "levels of detail" in page and page.count("<tr><td>L") == len(res["levels"])
