"""The reference's "thesis" leaf model (reference/scene_dict.py leaf_bsdf(model="thesis"): back albedo on
the back face, Cook-Torrance layer on the front) against the real-time thesis shader
(RenderOptions(leaf_shader="thesis", translucency_model="lambertian")) on the single-leaf scene.

Flat normal maps and constant maps: the two renderers then share their physics for the sun, so their
images must agree to the pixel-footprint averaging; under the sky the reference also reflects the sky in
the specular layer, which the real-time shader leaves out (it lights its Cook-Torrance lobe with the sun
only): there the difference must be A_s(theta) L_sky on the front, A_s the specular albedo.
"""

from __future__ import annotations

import numpy as np
import pytest

from realtime import leaf_shading
from realtime.forward import RenderOptions, render_scene
from reference.render import render_reference
from scenes.leaf_material import species_material
from scenes.scene import Camera, Sun
from scenes.textures import LeafTextureSet

SIZE = 24
FRONT_R, BACK_R, TRANS = (0.30, 0.40, 0.20), (0.40, 0.50, 0.30), (0.20, 0.30, 0.10)


def two_sided_textures(n=16) -> LeafTextureSet:
    def full(c, k=3):
        return np.broadcast_to(np.asarray(c, np.float32), (n, n, k)).copy()

    normal = full((0.0, 0.0, 1.0))
    return LeafTextureSet(albedo=full(FRONT_R + (1.0,), 4), normal=normal, thickness=np.full((n, n), 0.2, np.float32),
                          translucency=full(TRANS), back_albedo=full(BACK_R + (1.0,), 4), back_normal=normal,
                          back_translucency=full(TRANS), name="two-sided").validate()


def _unused_hl2_maps(textures, material, mode="510nm", **_):
    n = textures.resolution[0]
    return {"front_lit": np.zeros((3, n, n, 3), np.float32), "back_lit": np.zeros((3, n, n, 3), np.float32),
            "tint_front": np.ones((n, n, 3), np.float32), "tint_back": np.ones((n, n, 3), np.float32)}


def _scene(position, sun=(0.35, 0.45, 0.82)):
    from scenes.catalogue import get_scene

    scene = get_scene("leaf")
    scene.cameras["test"] = Camera(position=position, target=(0.0, 0.06, 0.0), up=(0, 1, 0), fov_y_deg=12.0,
                                   width=SIZE, height=SIZE)
    scene.sun = Sun(direction=sun, irradiance=(3.0, 2.85, 2.6))
    return scene


def _pair(monkeypatch, scene, *, sky, sky_specular=True, reference=None):
    monkeypatch.setattr(leaf_shading, "hl2_maps", _unused_hl2_maps)
    textures = two_sided_textures()
    rt = render_scene(scene, camera="test", textures=textures,
                      options=RenderOptions(supersample=4, ao=False, sky=sky, leaf_shader="thesis",
                                            translucency_model="lambertian", sky_specular=sky_specular))
    ref = reference or render_reference(scene, camera="test", spp=64, passes=4, textures=textures, sky=sky,
                                        leaf_model="thesis")
    m = (rt[..., 3] == 1.0) & (ref.mean[..., 3] > 0.9999)
    return rt, ref, m


# near the sun's mirror direction (a highlight), off it, behind the leaf (transmission), the back face lit
CAMERAS = {"highlight": (-0.112, -0.084, 0.262), "front": (0.12, 0.02, 0.30), "grazing": (0.29, 0.07, 0.135),
           "through": (-0.04, 0.07, -0.32)}


@pytest.mark.parametrize("camera", list(CAMERAS))
def test_sunlit_leaf_matches_the_thesis_shader(monkeypatch, mitsuba_variant, camera):
    """Sun only: front reflection + specular, transmission seen from behind; the images agree per pixel."""
    scene = _scene(CAMERAS[camera])
    rt, ref, m = _pair(monkeypatch, scene, sky=False)
    assert m.sum() > 40
    np.testing.assert_allclose(ref.mean[m][:, :3], rt[m][:, :3], rtol=2e-3, atol=1e-5)
    if camera == "highlight":    # the specular layer is really in both images
        diffuse = np.asarray(FRONT_R) / np.pi * np.asarray(scene.sun.irradiance) * scene.sun.unit_direction()[2]
        assert rt[m][:, 1].max() > 1.3 * diffuse[1]


def test_back_face_reflects_with_the_back_albedo(monkeypatch, mitsuba_variant):
    """Sun and camera behind the leaf: both renderers reflect with the back albedo, no highlight."""
    scene = _scene((0.06, 0.10, -0.32), sun=(-0.35, 0.45, -0.82))
    rt, ref, m = _pair(monkeypatch, scene, sky=False)
    l = scene.sun.unit_direction()
    expected = np.asarray(BACK_R) / np.pi * np.asarray(scene.sun.irradiance) * -l[2]
    np.testing.assert_allclose(ref.mean[m][:, :3], np.broadcast_to(expected, (m.sum(), 3)), rtol=1e-3)
    np.testing.assert_allclose(rt[m][:, :3], np.broadcast_to(expected, (m.sum(), 3)), rtol=1e-4)


def test_sky_adds_the_specular_albedo_on_the_front(monkeypatch, mitsuba_variant):
    """Under the constant sky L the reference also reflects the sky specularly: without its sky-specular
    term the real-time leaf misses A_s(theta) L (reference - real-time, A_s by quadrature of the NumPy
    Cook-Torrance at the view angle); with it (the default, realtime.bake.sky_specular) the two agree."""
    scene = _scene(CAMERAS["front"])
    rt_on, ref, m_on = _pair(monkeypatch, scene, sky=True)
    diff_on = (ref.mean[m_on][:, :3] - rt_on[m_on][:, :3]).mean(axis=0)
    sigma_on = np.sqrt(ref.variance[m_on].mean(axis=0) / m_on.sum())
    rt, ref, m = _pair(monkeypatch, scene, sky=True, sky_specular=False, reference=ref)
    mat = species_material(scene.leaf_textures.species)
    v = np.asarray(scene.camera("test").position) - np.array([0.0, 0.06, 0.0])
    v /= np.linalg.norm(v)
    n_th, n_ph = 360, 180
    th = (np.arange(n_th) + 0.5) * (np.pi / 2) / n_th
    ph = (np.arange(n_ph) + 0.5) * 2 * np.pi / n_ph
    TH, PH = np.meshgrid(th, ph, indexing="ij")
    dirs = np.stack([np.sin(TH) * np.cos(PH), np.sin(TH) * np.sin(PH), np.cos(TH)], -1).reshape(-1, 3)
    w = (np.sin(TH) * (np.pi / 2 / n_th) * (2 * np.pi / n_ph)).reshape(-1)
    a_s = float(np.sum(leaf_shading.cook_torrance_radiance(np.broadcast_to([0, 0, 1.0], dirs.shape),
                                                           np.broadcast_to(v, dirs.shape), dirs, mat.roughness,
                                                           mat.ior) * w))
    diff = (ref.mean[m][:, :3] - rt[m][:, :3]).mean(axis=0)
    sigma = np.sqrt(ref.variance[m].mean(axis=0) / m.sum())
    expected = a_s * np.asarray(scene.sky.radiance)
    assert 0.02 < a_s < 0.08
    np.testing.assert_allclose(diff, expected, rtol=0.15, atol=5 * sigma.max())
    # with the term the remaining difference is within the reference's noise and well below A_s L
    assert np.all(np.abs(diff_on) < np.maximum(5 * sigma_on, 0.15 * expected))
