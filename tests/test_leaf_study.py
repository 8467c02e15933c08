"""The leaf study end to end at toy size: every comparison scored, pictures written, report rendered."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np


def test_leaf_section_small(mitsuba_variant, tmp_path):
    from comparison.leaf_study import COMPARISONS, QUICK_LEAF_STUDY, leaf_section, score_key
    from comparison.report import leaf_html

    study = replace(QUICK_LEAF_STUDY, resolution=16, spp=128, grid=32,
                    directions=((50.0, 10.0, "front"), (35.0, 200.0, "back")), slab_thickness_mm=(0.17,),
                    slab_spp=1024, ablation=True, btdf_incidence_deg=(30.0,), btdf_spp=1 << 10)
    sec = leaf_section(tmp_path, study=study)
    assert len(sec["rows"]) == 2
    for row in sec["rows"]:
        assert set(row["scores"]) == {score_key(key, against) for _, key, against in COMPARISONS}
        for sc in row["scores"].values():
            assert all(np.isfinite(sc[k]) for k in ("relmse", "flip_ldr", "ciede2000_mean", "luminance_ratio"))
            assert 0.0 <= sc["within_3pct"] <= 1.0
        for rel in row["images"].values():
            assert (tmp_path / rel).stat().st_size > 0
    # the HL2 projection is a small effect next to the others; the Lambertian baseline the largest
    m = sec["metrics"]
    assert 0.8 < m["projection luminance_ratio_median"] < 1.4
    assert m["lambertian relmse_mean"] > m["projection relmse_mean"]
    assert Path(tmp_path / sec["plots"]["error_vs_elevation"]).exists()
    assert Path(tmp_path / sec["plots"]["slab_btdf"]).exists()
    # the forward-peaked reference is what the study scores against; the ablation rows are there too
    assert "HG g = 0.9" in sec["study"]["reference_medium"]
    assert "thesis_g0_reference relmse_mean" in m
    assert len(sec["btdf"]["rows"]) == 1 and sec["btdf"]["rows"][0]["T"] > 0
    html = leaf_html(sec)
    assert "per-direction multipole" in html and "noise ceiling" in html and "g = 0 reference" in html
