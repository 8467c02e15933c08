"""The sun-visibility measurement: without shadows, exactly the reference's shadowed pixels are wrong;
with the default shadow map, far fewer."""

import pytest

from comparison.visibility import visibility_table


def test_visibility_table_bounds(mitsuba_variant):
    table = visibility_table(size=64, spp=16, filters=("off", "poisson12"), sizes=(2048,), supersample=2)
    off, poisson = table["rows"]
    assert table["pixels"] > 200 and table["shadowed_fraction_reference"] > 0.05
    assert off["wrong_fraction"] == pytest.approx(table["shadowed_fraction_reference"], abs=0.02)
    assert poisson["wrong_fraction"] < 0.5 * off["wrong_fraction"]


def test_ground_shadow_table_bounds(mitsuba_variant):
    """The leaves' shadows on the ground (comparison.ground_shadow): with the shadow map off every shadowed
    ground pixel is wrong; the default filter gets most of them right."""
    from comparison.ground_shadow import ground_shadow_table

    table = ground_shadow_table(size=64, spp=16, filters=("off", "poisson12"), sizes=(2048,), supersample=2)
    off, poisson = table["rows"]
    assert table["pixels"] > 1000 and table["shadowed_fraction_reference"] > 0.03
    assert off["wrong_fraction"] == pytest.approx(table["shadowed_fraction_reference"], abs=0.01)
    assert poisson["wrong_fraction"] < 0.5 * off["wrong_fraction"]
