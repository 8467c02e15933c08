"""The reference bark (reference/scene_dict.py, bark_bsdf): Mitsuba's twosided / normalmap / diffuse with the
bark maps, against the real-time conventions (realtime/bark_shading.py) and the GL branch pass.

One flat bark quad (tests/test_bark_shader.py's), direct sun only (max_depth 2, no sky): with constant
maps, or maps constant over the sampled regions, every path sample of a pixel has the same radiance, so
the comparisons are exact up to float rounding, not Monte Carlo noise.
"""

from __future__ import annotations

import numpy as np
import pytest

from realtime import forward
from realtime.forward import RenderOptions, render_scene
from realtime.shadow import ShadowSettings
from reference.scene_dict import encode_normal_map
from scenes.bark import BarkTextureSet
from tests.helpers import uniform_textures
from tests.test_bark_shader import RES, Quad, camera_towards, scene_for, texel_grid, twin


def _constant_bark(normal, albedo=(0.3, 0.25, 0.2)) -> BarkTextureSet:
    n = np.asarray(normal, np.float64)
    n = n / np.linalg.norm(n)
    return BarkTextureSet(albedo=np.broadcast_to(np.asarray(albedo, np.float32), (RES, RES, 3)).copy(),
                          normal=np.broadcast_to(n.astype(np.float32), (RES, RES, 3)).copy(),
                          height=np.full((RES, RES), 0.5, np.float32), name="constant").validate()


def _mitsuba(monkeypatch, quad, scene, bark, spp=16):
    import mitsuba as mi

    import reference.scene_dict as sd

    monkeypatch.setattr(sd, "scene_assets", lambda _scene: [quad.asset()])
    d = sd.mitsuba_scene_dict(scene, camera="test", textures=uniform_textures(), max_depth=2, sky=False,
                              bark_textures=bark)
    return np.asarray(mi.render(mi.load_dict(d), spp=spp, seed=1), dtype=np.float64)


def conty_shadowing(cos_d, cos_l):
    """The bump-terminator shadowing function of Conty Estevez, Lecocq & Stein 2019 ("A Microfacet-Based
    Shadowing Function to Solve the Bump Terminator Problem", Ray Tracing Gems ch. 12): with
    ``cos_d`` the cosine between the mapped and the geometric normal and ``cos_l`` the light's cosine to
    the geometric normal, ``alpha^2 = clamp(tan^2(d) / 8, 0, 1)`` and
    ``G = 2 / (1 + sqrt(1 + alpha^2 tan^2(l)))``. Mitsuba 3.9.1's ``normalmap`` multiplies its nested
    BSDF by G (found by evaluating it against n.l; Mitsuba's docs do not mention it)."""
    tan2_d = (1.0 - cos_d ** 2) / cos_d ** 2
    a2 = np.clip(0.125 * tan2_d, 0.0, 1.0)
    tan2_l = (1.0 - cos_l ** 2) / np.maximum(cos_l ** 2, 1e-12)
    return 2.0 / (1.0 + np.sqrt(1.0 + a2 * tan2_l))


def test_normal_map_encoding():
    n = np.array([[[0.6, -0.8, 0.0], [0.0, 0.0, 1.0]]], np.float32)
    np.testing.assert_allclose(encode_normal_map(n), [[[0.8, 0.1, 0.5], [0.5, 0.5, 1.0]]], rtol=1e-6)


# tilted normal maps (tangent space) and suns that tell +x from -x and +y from -y
_T, _B, _N = Quad().T, Quad().B, Quad().N
NORMAL_CASES = {
    "tilt+x": ((0.5, 0.0, 1.0), _N + 0.9 * _T, _N + 0.3 * _T + 0.2 * _B),
    "tilt-y": ((0.0, -0.6, 1.0), _N + 0.8 * _B - 0.2 * _T, _N - 0.4 * _T),
    "tilt-x+y": ((-0.4, 0.35, 1.0), _N - 0.5 * _T + 0.6 * _B, _N + 0.2 * _B + 0.3 * _T),
    "inside": ((0.45, 0.3, 1.0), -_N + 0.9 * _T + 0.4 * _B, -_N + 0.3 * _T),
}


@pytest.mark.parametrize("case", list(NORMAL_CASES))
def test_mitsuba_normal_map_frame_is_the_realtime_frame(monkeypatch, mitsuba_variant, case):
    """x along +u (dp/du), y along +v, z out of the surface (mirrored inside a tube): the reference's
    pixels equal the real-time R/pi E max(n.l, 0) (times Mitsuba's shadowing term G, see
    :func:`conty_shadowing`), and not the value with n's x or y mirrored. The cases keep the mapped normal
    facing the viewer, where Mitsuba's normalmap and the shader agree."""
    normal, sun, view = NORMAL_CASES[case]
    quad = Quad()
    scene = scene_for(camera_towards(quad, view), sun=tuple(sun))
    bark = _constant_bark(normal)
    img = _mitsuba(monkeypatch, quad, scene, bark)
    ref, uv = twin(quad, scene, bark, mode="normal", sky=False)
    side = 1.0 if view @ quad.N > 0 else -1.0                 # inside: the mirrored frame
    nt = np.asarray(normal) / np.linalg.norm(normal)
    n = nt[0] * quad.T + nt[1] * quad.B + side * nt[2] * quad.N
    l = scene.sun.unit_direction()
    assert n @ view > 0.2 and n @ l > 0.2
    G = conty_shadowing(nt[2], abs(float(quad.N @ l)))
    assert G < 0.999                                           # the term is there, and accounted for
    a, b = quad.uv_range
    m = (img[..., 3] > 0.9999) & np.all((uv > a + 0.02) & (uv < b - 0.02), axis=-1)
    assert m.sum() > 300
    np.testing.assert_allclose(img[m][:, :3], G * ref[m], rtol=1e-4, atol=1e-6)
    for flip in [f for f, c in (((-1, 1, 1), nt[0]), ((1, -1, 1), nt[1])) if c != 0]:
        wrong, _ = twin(quad, scene, _constant_bark(np.multiply(normal, flip)), mode="normal", sky=False)
        assert np.abs(wrong[m] - ref[m]).max() > 0.05 * ref[m].max(), flip


def test_albedo_texture_orientation_and_repeat_match_the_gl_side(monkeypatch, mitsuba_variant):
    """Four quadrant colours, two tiles per uv unit: at pixels well inside a quadrant, Mitsuba, the GL
    branch pass and the closed form R_quadrant / pi E N.l agree (v up, rows stored top first)."""
    uu, vv = texel_grid()
    colours = np.array([[0.05, 0.30, 0.10], [0.40, 0.10, 0.05], [0.10, 0.10, 0.45], [0.35, 0.35, 0.30]])
    quadrant = (uu >= 0.5).astype(int) + 2 * (vv >= 0.5).astype(int)
    flat = np.zeros((RES, RES, 3), np.float32)
    flat[..., 2] = 1.0
    bark = BarkTextureSet(albedo=colours[quadrant].astype(np.float32), normal=flat,
                          height=np.full((RES, RES), 0.5, np.float32), name="quadrants").validate()
    quad = Quad(uv_range=(0.0, 1.0))
    scene = scene_for(camera_towards(quad, quad.N + 0.3 * quad.T + 0.2 * quad.B), sun=tuple(quad.N + 0.2 * quad.B),
                      repeat=2)
    img = _mitsuba(monkeypatch, quad, scene, bark)
    monkeypatch.setattr(forward, "scene_assets", lambda _scene: [quad.asset()])
    gl = render_scene(scene, camera="test", textures=uniform_textures(), bark_textures=bark,
                      options=RenderOptions(supersample=1, ao=False, sky=False, shadows=ShadowSettings(filter="off"),
                                            bark_shader="normal"))
    _, uv = quad.pixels(scene.camera("test"))
    st = (2.0 * uv) % 1.0                                    # position inside the tile
    margin = 2.0 / RES                                       # clear of bilinear blending across a border
    inner = np.all((np.abs(st - 0.5) > margin) & (st > margin) & (st < 1 - margin), axis=-1)
    inner &= np.all((uv > 0.01) & (uv < 0.99), axis=-1)
    m = inner & (img[..., 3] > 0.9999) & (gl[..., 3] == 1.0)
    q = (st[..., 0] >= 0.5).astype(int) + 2 * (st[..., 1] >= 0.5).astype(int)
    assert all(np.count_nonzero(m & (q == k)) > 20 for k in range(4))
    l = scene.sun.unit_direction()
    expected = colours[q] / np.pi * np.asarray(scene.sun_irradiance()) * float(quad.N @ l)
    np.testing.assert_allclose(img[m][:, :3], expected[m], rtol=1e-4)
    np.testing.assert_allclose(gl[m][:, :3], expected[m], rtol=1e-5)
