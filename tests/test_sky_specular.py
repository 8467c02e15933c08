"""The prefiltered Preetham sky of the leaf's specular term (realtime.bake.sky_specular) against
brute-force integrations: Monte Carlo over the sphere with the analytic sky, independent of the bake's
grid quadrature."""

import math

import numpy as np
import pytest

from realtime.bake.sky_specular import (latlong_lookup, lobe_weight, prefilter_sky, sky_specular,
                                        specular_albedo_table)
from scenes.sky import envmap_directions, sky_radiance_rgb

SUN = np.array([0.45, 0.8, 0.4]) / np.linalg.norm([0.45, 0.8, 0.4])
M, ETA = 0.3, 1.48


def _sphere(n, seed):
    rng = np.random.default_rng(seed)
    d = rng.standard_normal((n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _sky(d):
    L = np.asarray(sky_radiance_rgb(d, SUN, 3.0), np.float64)
    return np.where(d[:, 1:2] > 0, L, 0.0)


def _ct(n, v, l, m, eta):
    """The shader's Cook-Torrance BRDF times n.l (lib/cook_torrance.glsl), written out again."""
    nl, nv = l @ n, float(v @ n)
    h = l + v
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    nh, vh = h @ n, np.maximum(h @ v, 1e-6)
    c2 = nh ** 2
    d = np.exp((c2 - 1) / (m * m * c2)) / (math.pi * m * m * c2 * c2)
    s2 = (1 - vh ** 2) / eta ** 2
    ct = np.sqrt(1 - s2)
    f = 0.5 * (((vh - eta * ct) / (vh + eta * ct)) ** 2 + ((eta * vh - ct) / (eta * vh + ct)) ** 2)
    g = np.minimum(1, np.minimum(2 * nh * nv / vh, 2 * nh * nl / vh))
    return np.where(nl > 0, d * f * g / (4 * nv), 0.0)


@pytest.fixture(scope="module")
def prefiltered():
    return prefilter_sky(SUN, 3.0, M, width=32)


def test_prefiltered_texels_match_monte_carlo(prefiltered):
    dirs, _, _ = envmap_directions(32)
    l = _sphere(400_000, 1)
    L = _sky(l)
    for j, i in ((2, 5), (6, 20), (10, 11), (14, 30)):   # zenith to just above the horizon
        r = dirs[j, i]
        w = lobe_weight(r[None, :], l, M)
        expected = (w[:, None] * L).sum(axis=0) / w.sum()
        np.testing.assert_allclose(prefiltered[j, i], expected, rtol=0.03)


def test_directional_albedo_matches_monte_carlo():
    table = specular_albedo_table(M, ETA, n=8)
    rng = np.random.default_rng(2)
    u = rng.random((400_000, 2))
    z = u[:, 0]
    s = np.sqrt(1 - z ** 2)
    l = np.stack([s * np.cos(2 * np.pi * u[:, 1]), s * np.sin(2 * np.pi * u[:, 1]), z], 1)
    n = np.array([0.0, 0.0, 1.0])
    for i in (1, 4, 7):
        mv = (i + 0.5) / 8
        v = np.array([math.sqrt(1 - mv * mv), 0.0, mv])
        expected = 2 * math.pi * _ct(n, v, l, M, ETA).mean()
        assert table[i] == pytest.approx(expected, rel=0.03)
    assert 0.0 < table.min() and table.max() < 1.0


def test_split_sum_against_the_full_integral(prefiltered):
    """The split-sum product E(n.v) P(r) against the brute-force integral of L_sky f (n.l): exact for a
    constant sky; for the Preetham sky at m = 0.3 measured 0.3-2.8 % off (upward-facing leaf, three views)."""
    table = specular_albedo_table(M, ETA)
    l = _sphere(400_000, 3)
    L = _sky(l)
    n = np.array([0.0, 1.0, 0.0])
    for v in ([0.3, 0.8, 0.2], [-0.6, 0.5, 0.1], [0.1, 0.9, -0.5]):
        v = np.asarray(v) / np.linalg.norm(v)
        full = 4 * np.pi * (_ct(n, v, l, M, ETA)[:, None] * L).mean(axis=0)
        split = sky_specular(n, v, prefiltered, table)
        np.testing.assert_allclose(split, full, rtol=0.05)


def test_latlong_lookup_reads_texel_centres(prefiltered):
    dirs, _, _ = envmap_directions(32)
    np.testing.assert_allclose(latlong_lookup(prefiltered, dirs[3:12, 4:9]), prefiltered[3:12, 4:9], rtol=1e-5,
                               atol=1e-7)


def test_rejects_a_lobe_narrower_than_the_source_grid():
    from scenes.errors import CanopyError

    with pytest.raises(CanopyError, match="roughness"):
        prefilter_sky(SUN, 3.0, 0.01)


@pytest.mark.parametrize("view", [(0.05, 0.08, 0.32), (0.25, 0.2, 0.12)])
def test_leaf_shader_sky_specular_matches_the_twin(monkeypatch, view):
    """The thesis leaf shader under the Preetham sky against its NumPy twin (leaf_shading.shade_leaf with
    the same prefiltered sky), and the term is a visible part of the front's radiance."""
    from dataclasses import replace

    from realtime import leaf_shading
    from scenes.scene import Camera, Sky
    from tests import test_leaf_shader as t

    monkeypatch.setattr(leaf_shading, "hl2_maps", t.fake_hl2_maps)
    cam = Camera(position=view, target=(0.0, 0.06, 0.0), up=(0, 1, 0), fov_y_deg=27.0)
    scene = t.scene_with(cam, (0.35, 0.45, 0.82))
    scene.sky = Sky(model="preetham", turbidity=3.0, scale=0.025)
    image = t.render(scene, leaf_material=t.MATERIAL)
    plain = t.render(scene, leaf_material=t.MATERIAL, sky_specular=False)
    ref, u, v = t.reference(scene, t.MATERIAL)
    m = (image[..., 3] == 1.0) & (u > 0.06) & (u < 0.94) & (v > 0.06) & (v < 0.94)
    assert m.sum() > 100
    np.testing.assert_allclose(image[m][:, :3], ref[m], rtol=2e-3, atol=2e-4 * float(ref[m].max()))
    term = (image - plain)[m][:, :3]
    assert term.min() >= -1e-6 and term[:, 2].mean() > 0.02 * image[m][:, 2].mean()
