"""The thesis leaf shader (realtime/leaf_hl2.frag.glsl) against its NumPy twin (realtime/leaf_shading.py)
and closed forms, on the single-leaf scene.

Maps are affine in (u, v): bilinear filtering reproduces an affine function exactly between texel
centres (and the leaf is magnified, so only mip level 0 is read), so the NumPy side can evaluate every
"texture" analytically at the uv of each pixel centre, found by intersecting the pixel's ray with the
leaf plane."""

from dataclasses import replace

import numpy as np
import pytest

from realtime import leaf_shading
from realtime.forward import RenderOptions, render_scene
from scenes.catalogue import get_scene
from scenes.leaf_material import leaf_material
from scenes.scene import Camera, Sun
from scenes.textures import LeafTextureSet
from tests.helpers import uniform_textures

RES = 16
SIZE = 64


def _grid(n=RES):
    u = (np.arange(n) + 0.5) / n
    v = 1.0 - (np.arange(n) + 0.5) / n          # row 0 = top = v near 1
    uu, vv = np.meshgrid(u, v)
    return uu, vv


# affine maps: value = a + b u + c v, per channel
MAPS = {
    "albedo": ([0.20, 0.35, 0.10], [0.10, -0.08, 0.05], [0.05, 0.10, -0.04]),
    "back_albedo": ([0.25, 0.30, 0.15], [-0.05, 0.06, 0.04], [0.08, -0.05, 0.03]),
    "translucency": ([0.15, 0.30, 0.05], [0.06, 0.05, 0.02], [-0.04, 0.06, 0.01]),
    "back_translucency": ([0.12, 0.25, 0.06], [0.03, -0.04, 0.02], [0.05, 0.03, -0.01]),
    "normal": ([0.05, -0.10, 0.95], [0.30, 0.00, -0.05], [0.00, 0.25, 0.02]),
    "back_normal": ([-0.08, 0.12, 0.93], [-0.20, 0.05, 0.03], [0.04, -0.30, 0.04]),
    "tint_front": ([0.6, 1.0, 0.2], [0.2, 0.0, 0.1], [-0.1, 0.0, 0.05]),
    "tint_back": ([0.5, 1.0, 0.3], [-0.1, 0.0, 0.1], [0.2, 0.0, -0.05]),
}
for i in range(3):
    MAPS[f"front_lit{i}"] = ([0.030 + 0.01 * i, 0.050, 0.010 + 0.004 * i], [0.010, -0.02 * i, 0.004], [0.02, 0.005, -0.003 * i])
    MAPS[f"back_lit{i}"] = ([0.040, 0.030 + 0.01 * i, 0.020], [-0.01 * i, 0.01, 0.002], [0.015, -0.01, 0.004 * i])


def affine(name, u, v):
    a, b, c = (np.asarray(x, np.float64) for x in MAPS[name])
    return a + b * np.asarray(u)[..., None] + c * np.asarray(v)[..., None]


def affine_textures():
    uu, vv = _grid()
    f = lambda k: affine(k, uu, vv).astype(np.float32)  # noqa: E731
    albedo = np.concatenate([f("albedo"), np.ones((RES, RES, 1), np.float32)], axis=-1)
    back = np.concatenate([f("back_albedo"), np.ones((RES, RES, 1), np.float32)], axis=-1)
    # normals deliberately not unit (affine); the shader normalises after filtering (no validate())
    return LeafTextureSet(albedo=albedo, normal=f("normal"), thickness=np.full((RES, RES), 0.2, np.float32),
                          translucency=f("translucency"), back_albedo=back, back_normal=f("back_normal"),
                          back_translucency=f("back_translucency"), name="affine")


def fake_hl2_maps(textures, material, mode="510nm", **_):
    uu, vv = _grid()
    return {"front_lit": np.stack([affine(f"front_lit{i}", uu, vv) for i in range(3)]).astype(np.float32),
            "back_lit": np.stack([affine(f"back_lit{i}", uu, vv) for i in range(3)]).astype(np.float32),
            "tint_front": affine("tint_front", uu, vv).astype(np.float32),
            "tint_back": affine("tint_back", uu, vv).astype(np.float32)}


def constant_hl2_maps(c_front_lit, c_back_lit):
    def maps(textures, material, mode="510nm", **_):
        n = textures.resolution[0]
        full = lambda c: np.broadcast_to(np.asarray(c, np.float32), (3, n, n, 3)).copy()  # noqa: E731
        return {"front_lit": full(c_front_lit), "back_lit": full(c_back_lit),
                "tint_front": np.ones((n, n, 3), np.float32), "tint_back": np.ones((n, n, 3), np.float32)}
    return maps


def scene_with(camera: Camera, sun_dir=None):
    scene = get_scene("leaf")
    scene.cameras["test"] = replace(camera, width=SIZE, height=SIZE)
    if sun_dir is not None:
        scene.sun = Sun(direction=tuple(sun_dir), irradiance=scene.sun.irradiance)
    return scene


def mirror_camera(scene, sun_dir, side=+1.0, dist=0.32):
    """A camera near the mirror direction of the sun about the leaf normal (a highlight in view)."""
    l = np.asarray(sun_dir, float) / np.linalg.norm(sun_dir)
    r = np.array([-l[0], -l[1], l[2]])
    r[2] = side * abs(r[2])
    target = np.array([0.0, 0.06, 0.0])
    return Camera(position=tuple(target + dist * r), target=tuple(target), up=(0, 1, 0), fov_y_deg=27.0,
                  width=SIZE, height=SIZE)


def pixel_inputs(scene):
    """Per pixel centre: (mask, world point, uv) on the leaf plane."""
    cam = scene.camera("test")
    leaf = scene.leaves[0]
    t, b, n = leaf.frame()
    p0 = np.asarray(leaf.petiole, float)
    o = np.asarray(cam.position, float)
    d = cam.pixel_directions()
    s = ((p0 - o) @ n) / (d @ n)
    x = o + s[..., None] * d
    u = (x - p0) @ t / leaf.width + 0.5
    v = (x - p0) @ b / leaf.length
    return x, u, v, (t, b, n)


def reference(scene, material, *, textures_fn=affine, maps=None, translucency_model="hl2", sky=True, params=None):
    x, u, v, (t, b, n) = pixel_inputs(scene)
    P = x.reshape(-1, 3)
    uf, vf = u.ravel(), v.ravel()
    tex = lambda k: textures_fn(k, uf, vf)  # noqa: E731
    hl2 = lambda side: np.stack([tex(f"{side}_lit{i}") for i in range(3)], axis=1)  # noqa: E731
    model, L = scene.sky_ambient()
    sky_spec = None
    if sky:    # the renderer's prefiltered sky in the Cook-Torrance layer (realtime.bake.sky_specular)
        from realtime.bake.sky_specular import sky_specular_maps
        from realtime.params import ShadingParams

        m = min(max(material.roughness * (params or ShadingParams()).roughness_scale, 1e-3), 1.0)
        sky_spec = sky_specular_maps(scene, m, material.ior)
    out = leaf_shading.shade_leaf(
        normal=np.broadcast_to(n, P.shape), tangent=np.broadcast_to(np.append(t, 1.0), (len(P), 4)), world=P,
        camera_pos=scene.camera("test").position, sun_dir=scene.sun.unit_direction(),
        sun_irradiance=scene.sun_irradiance(), front_albedo=tex("albedo"), back_albedo=tex("back_albedo"),
        front_normal=tex("normal"), back_normal=tex("back_normal"), front_translucency=tex("translucency"),
        back_translucency=tex("back_translucency"), hl2_front_lit=hl2("front"), hl2_back_lit=hl2("back"),
        tint_front=tex("tint_front"), tint_back=tex("tint_back"), roughness=material.roughness, ior=material.ior,
        sky_model=model, sky_radiance=L if sky else (0.0, 0.0, 0.0), translucency_model=translucency_model,
        params=params, sky_specular=sky_spec)
    return out.reshape(u.shape + (3,)), u, v


def render(scene, **kw):
    opts = dict(supersample=1, ao=False, leaf_shader="thesis")
    opts.update(kw)
    return render_scene(scene, camera="test", textures=kw.pop("textures", None) or affine_textures(),
                        options=RenderOptions(**{k: v for k, v in opts.items() if k != "textures"}))


MATERIAL = replace(leaf_material("broadleaf"), roughness=0.25)
SUN = (0.35, 0.45, 0.82)
SUN_BEHIND = (0.35, 0.45, -0.82)
CAMERAS = {
    "front": Camera(position=(0.05, 0.08, 0.32), target=(0.0, 0.06, 0.0), up=(0, 1, 0)),
    "back": Camera(position=(-0.04, 0.07, -0.32), target=(0.0, 0.06, 0.0), up=(0, 1, 0)),
    "grazing": Camera(position=(0.29, 0.07, 0.135), target=(0.0, 0.06, 0.0), up=(0, 1, 0)),
}


def cases():
    for name, cam in CAMERAS.items():
        for sun in (SUN, SUN_BEHIND):
            yield pytest.param(cam, sun, id=f"{name}-{'sun-front' if sun[2] > 0 else 'sun-back'}")
    yield pytest.param(mirror_camera(None, SUN, +1), SUN, id="mirror-front")
    yield pytest.param(mirror_camera(None, SUN_BEHIND, -1), SUN_BEHIND, id="mirror-back")


@pytest.mark.parametrize("camera, sun", list(cases()))
def test_gl_matches_numpy(monkeypatch, camera, sun):
    monkeypatch.setattr(leaf_shading, "hl2_maps", fake_hl2_maps)
    scene = scene_with(camera, sun)
    image = render(scene, leaf_material=MATERIAL)
    ref, u, v = reference(scene, MATERIAL)
    m = (image[..., 3] == 1.0) & (u > 0.06) & (u < 0.94) & (v > 0.06) & (v < 0.94)
    assert m.sum() > 100
    np.testing.assert_allclose(image[m][:, :3], ref[m], rtol=1e-3, atol=1e-4 * float(ref[m].max()))


@pytest.mark.parametrize("camera, sun", [pytest.param(CAMERAS["front"], SUN, id="front-sun-front"),
                                         pytest.param(CAMERAS["front"], SUN_BEHIND, id="front-sun-back"),
                                         pytest.param(mirror_camera(None, SUN, +1), SUN, id="mirror-front")])
def test_gl_matches_numpy_with_shading_params(monkeypatch, camera, sun):
    """realtime.params in the shader (translucency tint, roughness scale, sky scale, indirect sun; AO off,
    so its strength is moot) against the NumPy twin's formulas."""
    from realtime.params import ShadingParams

    monkeypatch.setattr(leaf_shading, "hl2_maps", fake_hl2_maps)
    params = ShadingParams(translucency_scale=1.4, translucency_tint_r=0.5, translucency_tint_b=2.0,
                           roughness_scale=1.6, sky_scale=1.7, indirect_sun=0.05)
    scene = scene_with(camera, sun)
    image = render(scene, leaf_material=MATERIAL, params=params)
    ref, u, v = reference(scene, MATERIAL, params=params)
    base, _, _ = reference(scene, MATERIAL)
    m = (image[..., 3] == 1.0) & (u > 0.06) & (u < 0.94) & (v > 0.06) & (v < 0.94)
    assert m.sum() > 100 and np.abs(ref[m] - base[m]).max() > 0.05 * float(base[m].max())
    np.testing.assert_allclose(image[m][:, :3], ref[m], rtol=1e-3, atol=1e-4 * float(ref[m].max()))


def test_mirror_view_shows_a_highlight(monkeypatch):
    """Sanity of the comparison above: the specular term is a large part of the mirror view."""
    monkeypatch.setattr(leaf_shading, "hl2_maps", fake_hl2_maps)
    scene = scene_with(mirror_camera(None, SUN, +1), SUN)
    spec = render(scene, leaf_material=MATERIAL)
    diffuse = render(scene, leaf_material=replace(MATERIAL, ior=1.0))
    m = spec[..., 3] == 1.0
    assert (spec[m][:, 1] - diffuse[m][:, 1]).max() > 0.25 * diffuse[m][:, 1].max()


@pytest.mark.parametrize("camera, sun, lit", [(CAMERAS["back"], SUN, "front"), (CAMERAS["front"], SUN_BEHIND, "back"),
                                              (CAMERAS["grazing"], SUN_BEHIND, "back")])
def test_flat_constant_hl2_closed_form(monkeypatch, camera, sun, lit):
    """Flat normals, no specular (ior 1), constant HL2 map, no sky: L = E max(l_z, 0) c."""
    c_front_lit, c_back_lit = np.array([0.031, 0.052, 0.012]), np.array([0.022, 0.041, 0.017])
    monkeypatch.setattr(leaf_shading, "hl2_maps", constant_hl2_maps(c_front_lit, c_back_lit))
    scene = scene_with(camera, sun)
    image = render(scene, textures=uniform_textures(), leaf_material=replace(MATERIAL, ior=1.0), sky=False,
                   hl2_mode="rgb")
    l = scene.sun.unit_direction()
    n_lit = np.array([0, 0, 1.0]) if lit == "front" else np.array([0, 0, -1.0])
    expected = np.asarray(scene.sun_irradiance()) * max(l @ n_lit, 0.0) * (c_front_lit if lit == "front" else c_back_lit)
    m = image[..., 3] == 1.0
    assert m.sum() > 100
    np.testing.assert_allclose(image[m][:, :3], np.broadcast_to(expected, (m.sum(), 3)), rtol=1e-5)


def test_back_side_never_specular(monkeypatch):
    """Sun and eye on the back, mirror geometry: ior 1.48 and ior 1 give the same image; on the front,
    the same geometry shows a highlight."""
    monkeypatch.setattr(leaf_shading, "hl2_maps", fake_hl2_maps)
    glossy = replace(MATERIAL, roughness=0.1)
    back = scene_with(mirror_camera(None, SUN_BEHIND, -1), SUN_BEHIND)
    a = render(back, leaf_material=glossy)
    b = render(back, leaf_material=replace(glossy, ior=1.0))
    assert (a[..., 3] == 1.0).sum() > 100
    np.testing.assert_array_equal(a, b)
    front = scene_with(mirror_camera(None, SUN, +1), SUN)
    a = render(front, leaf_material=glossy)
    b = render(front, leaf_material=replace(glossy, ior=1.0))
    assert np.abs(a - b).max() > 0.1


@pytest.mark.parametrize("camera", list(CAMERAS))
def test_lambertian_translucency_switch_is_the_lambert_shader(camera):
    """Flat normals, no specular, Lambertian translucency: the thesis shader reduces to leaf_lambert."""
    scene = scene_with(CAMERAS[camera])
    textures = uniform_textures()
    lam = render_scene(scene, camera="test", textures=textures, options=RenderOptions(supersample=1, ao=False))
    th = render(scene, textures=textures, leaf_material=replace(MATERIAL, ior=1.0), translucency_model="lambertian")
    np.testing.assert_allclose(th, lam, rtol=1e-5, atol=1e-7)


def test_lambert_mode_is_the_default_and_its_closed_form():
    """The default leaf shader is the Lambertian one: seen from the unlit side of a uniform leaf, sun only
    and no shadow map, every covered pixel is the Lambertian translucency T / pi E_sun |N.l| (thesis
    section 3.3, Fig. 3.10)."""
    from realtime.shadow import ShadowSettings

    assert RenderOptions().leaf_shader == "lambert"
    scene = scene_with(CAMERAS["back"], SUN)
    image = render_scene(scene, camera="test", textures=uniform_textures(),
                         options=RenderOptions(supersample=1, ao=False, sky=False, shadows=ShadowSettings(filter="off")))
    l = scene.sun.unit_direction()
    expected = np.array([0.2, 0.3, 0.1]) / np.pi * np.asarray(scene.sun_irradiance()) * abs(l[2])
    m = image[..., 3] == 1.0
    assert m.sum() > 100
    np.testing.assert_allclose(image[m][:, :3], np.broadcast_to(expected, (m.sum(), 3)), rtol=1e-5)


def test_baked_hl2_flat_leaf():
    """The real bake path (cached): a flat uniform leaf transmits E l_z c_flat tint in the HL2 mode."""
    from realtime.translucency.bake import flat_leaf_coefficient

    textures = uniform_textures()
    material = replace(MATERIAL, ior=1.0)
    scene = scene_with(CAMERAS["back"], SUN)
    image = render(scene, textures=textures, leaf_material=material, sky=False)
    c = float(flat_leaf_coefficient(material, 0.2))
    T = np.array([0.2, 0.3, 0.1])
    expected = np.asarray(scene.sun_irradiance()) * scene.sun.unit_direction()[2] * c * T / T[1]
    m = image[..., 3] == 1.0
    np.testing.assert_allclose(image[m][:, :3].mean(axis=0), expected, rtol=0.02)


def test_bad_options():
    from scenes.errors import CanopyError

    scene = scene_with(CAMERAS["front"])
    with pytest.raises(CanopyError, match="leaf_shader"):
        render(scene, leaf_shader="phong")
