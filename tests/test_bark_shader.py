"""The branch shader (realtime/bark.frag.glsl) against its NumPy twin (realtime/bark_shading.py) and closed
forms: sampled pixels read back from the framebuffer.

The test geometry is one flat bark quad (an asset whose branch mesh is two triangles), so that every
pixel's world point, uv and tangent frame follow from intersecting its ray with the plane. The maps are
small (16 x 16) and magnified on screen, so the GPU reads mip level 0 with bilinear filtering, which
:func:`realtime.bark_shading.sample_bilinear` reproduces independently on the same texel arrays.
"""

from __future__ import annotations

import numpy as np
import pytest

from realtime import bark_shading, forward
from realtime.forward import RenderOptions, render_scene
from realtime.shadow import ShadowSettings
from scenes.assets import TreeAsset
from scenes.bark import BarkTextureSet
from scenes.errors import CanopyError
from scenes.mesh import Mesh
from scenes.scene import BarkTextureSpec, Camera, Scene, Sky, Sun
from tests.helpers import uniform_textures

RES = 16
SIZE = 64
QUAD_M = 0.4


def texel_grid(n=RES):
    u = (np.arange(n) + 0.5) / n
    v = 1.0 - (np.arange(n) + 0.5) / n          # row 0 = top = v near 1
    return np.meshgrid(u, v)


def smooth_bark(*, depth_mm=12.0, tile_mm=100.0) -> BarkTextureSet:
    """Smooth, valid maps (unit normals, albedo and height in [0, 1]); parallax scale 0.12 uv."""
    uu, vv = texel_grid()
    tau = 2 * np.pi
    albedo = np.stack([0.25 + 0.10 * np.sin(tau * uu + 0.3) + 0.06 * np.cos(tau * vv),
                       0.22 + 0.08 * np.sin(tau * vv + 1.1) + 0.05 * np.cos(tau * uu),
                       0.18 + 0.07 * np.cos(tau * (uu + vv))], axis=-1)
    n = np.stack([0.35 * np.sin(tau * (uu + vv)), 0.30 * np.cos(tau * (uu - 0.5 * vv)), np.ones_like(uu)], axis=-1)
    height = 0.5 + 0.45 * np.sin(tau * uu) * np.cos(tau * vv)
    return BarkTextureSet(albedo=albedo.astype(np.float32), normal=(n / np.linalg.norm(n, axis=-1, keepdims=True))
                          .astype(np.float32), height=height.astype(np.float32), depth_mm=depth_mm,
                          tile_mm=tile_mm, name="smooth").validate()


def flat_bark(albedo=(0.20, 0.15, 0.11), height=0.5, albedo_map=None) -> BarkTextureSet:
    a = np.broadcast_to(np.asarray(albedo, np.float32), (RES, RES, 3)).copy() if albedo_map is None else albedo_map
    normal = np.zeros((RES, RES, 3), np.float32)
    normal[..., 2] = 1.0
    return BarkTextureSet(albedo=a, normal=normal, height=np.full((RES, RES), height, np.float32), depth_mm=12.0,
                          tile_mm=100.0, name="flat").validate()


class Quad:
    """A flat bark quad: centre c, normal N, tangent T (+u), B = w N x T (+v), uv range [a, b]^2."""

    def __init__(self, *, w=1.0, uv_range=(0.15, 0.85), tilt_deg=30.0):
        self.N = np.array([0.2, 0.3, 1.0]) / np.linalg.norm([0.2, 0.3, 1.0])
        t0 = np.cross([0.0, 1.0, 0.0], self.N)
        t0 /= np.linalg.norm(t0)
        b0 = np.cross(self.N, t0)
        a = np.radians(tilt_deg)
        self.T = np.cos(a) * t0 + np.sin(a) * b0          # tangent rotated in the plane
        self.w = w
        self.B = w * np.cross(self.N, self.T)
        self.uv_range = uv_range
        self.c = np.zeros(3)

    def mesh(self) -> Mesh:
        a, b = self.uv_range
        corners = [(a, a), (b, a), (b, b), (a, b)]
        m = 0.5 * (a + b)
        pos = [self.c + (u - m) / (b - a) * QUAD_M * self.T + (v - m) / (b - a) * QUAD_M * self.B for u, v in corners]
        return Mesh(positions=np.array(pos), normals=np.tile(self.N, (4, 1)), uvs=np.array(corners),
                    indices=np.array([[0, 1, 2], [0, 2, 3]]), tangents=np.tile(np.append(self.T, self.w), (4, 1)),
                    branch_id=np.zeros(4), level=np.zeros(4), name="quad/branches").validate()

    def asset(self) -> TreeAsset:
        empty = Mesh(positions=np.zeros((0, 3)), normals=np.zeros((0, 3)), uvs=np.zeros((0, 2)),
                     indices=np.zeros((0, 3)), name="no-leaves")
        return TreeAsset(name="quad", branches=self.mesh(), leaves=empty, instances=[np.eye(4)])

    def pixels(self, cam: Camera):
        """Per pixel centre: world point (H, W, 3) and uv (H, W, 2) on the quad's plane."""
        o = np.asarray(cam.position, float)
        d = cam.pixel_directions()
        s = ((self.c - o) @ self.N) / (d @ self.N)
        x = o + s[..., None] * d
        a, b = self.uv_range
        m = 0.5 * (a + b)
        u = m + (x - self.c) @ self.T / QUAD_M * (b - a)
        v = m + (x - self.c) @ self.B / QUAD_M * (b - a)
        return x, np.stack([u, v], axis=-1)


def camera_towards(quad: Quad, direction, dist=1.0) -> Camera:
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    return Camera(position=tuple(quad.c + dist * d), target=tuple(quad.c), up=(0.0, 1.0, 0.0), fov_y_deg=30.0,
                  width=SIZE, height=SIZE)


def scene_for(cam: Camera, *, sun=(0.3, 0.8, 0.5), sky="constant", repeat=1) -> Scene:
    sky_ = Sky(model="constant", radiance=(0.12, 0.16, 0.24)) if sky == "constant" else \
        Sky(model="preetham", turbidity=3.0, scale=0.025)
    return Scene(name="bark-quad", cameras={"test": cam}, default_camera="test",
                 sun=Sun(direction=sun, irradiance=(3.0, 2.85, 2.6)), sky=sky_,
                 bark_textures=BarkTextureSpec(repeat=repeat))


def render(monkeypatch, quad, scene, bark, *, ao=None, **options):
    monkeypatch.setattr(forward, "scene_assets", lambda _scene: [quad.asset()])
    if ao is not None:
        def fake_ao(self, asset, textures, is_leaf, n):
            a = np.tile(np.asarray(ao, np.float32), (n, 1))
            return a, a
        monkeypatch.setattr(forward.SceneRenderer, "_ao", fake_ao)
    opts = dict(supersample=1, ao=ao is not None, shadows=ShadowSettings(filter="off"))
    opts.update(options)
    return render_scene(scene, camera="test", textures=uniform_textures(), bark_textures=bark,
                        options=RenderOptions(**opts))


def twin(quad, scene, bark, *, mode="parallax", ao=1.0, sky=True):
    """realtime.bark_shading's image of ``quad`` (the NumPy twin of bark.frag.glsl); ``sky=False``: sun only."""
    cam = scene.camera("test")
    x, uv = quad.pixels(cam)
    P = x.reshape(-1, 3)
    model, L = scene.sky_ambient() if sky else (0, (0.0, 0.0, 0.0))
    out = bark_shading.shade_bark(
        normal=np.broadcast_to(quad.N, P.shape), tangent=np.broadcast_to(np.append(quad.T, quad.w), (len(P), 4)),
        world=P, uv=uv.reshape(-1, 2), camera_pos=cam.position, sun_dir=scene.sun.unit_direction(),
        sun_irradiance=scene.sun_irradiance(), albedo=lambda st: bark_shading.sample_bilinear(bark.albedo, st),
        normal_map=lambda st: bark_shading.sample_bilinear(bark.normal, st),
        height=lambda st: bark_shading.sample_bilinear(bark.height, st)[:, 0], parallax_scale=bark.parallax_scale,
        mean_albedo=bark.mean_albedo, mode=mode, repeat=scene.bark_textures.repeat, sky_model=model,
        sky_radiance=L, ao=ao)
    return out.reshape(x.shape), uv


_Q = Quad()
CASES = {
    "front": dict(direction=_Q.N + 0.2 * _Q.T),
    "oblique": dict(direction=_Q.N + 1.2 * _Q.T + 0.5 * _Q.B),
    "grazing": dict(direction=0.4 * _Q.N - _Q.T + 0.3 * _Q.B),
    "inside": dict(direction=-_Q.N + 0.6 * _Q.T - 0.3 * _Q.B),
    "mirrored-uv": dict(direction=_Q.N + 0.8 * _Q.T - 0.6 * _Q.B, w=-1.0),
    "repeat-2": dict(direction=_Q.N - 0.7 * _Q.B, uv_range=(0.05, 0.45), repeat=2),
    # the sun 9 degrees behind the surface: mapped normals face it, the [N.l > 0] gate keeps it dark
    "sun-behind": dict(direction=_Q.N + 0.5 * _Q.T, sun=tuple(-0.15 * _Q.N + 0.99 * _Q.T)),
    "preetham-ao": dict(direction=_Q.N + 0.6 * _Q.B, sky="preetham", ao=(0.55, 0.6, 0.7)),
    "normal-only": dict(direction=_Q.N + 1.2 * _Q.T + 0.5 * _Q.B, mode="normal"),
    "lambert": dict(direction=_Q.N + 1.2 * _Q.T + 0.5 * _Q.B, mode="lambert"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_gl_matches_numpy(monkeypatch, case):
    c = dict(CASES[case])
    quad = Quad(w=c.pop("w", 1.0), uv_range=c.pop("uv_range", (0.15, 0.85)))
    mode, ao = c.pop("mode", "parallax"), c.pop("ao", None)
    scene = scene_for(camera_towards(quad, c.pop("direction")), **c)
    bark = smooth_bark()
    image = render(monkeypatch, quad, scene, bark, ao=ao, bark_shader=mode)
    ref, uv = twin(quad, scene, bark, mode=mode, ao=1.0 if ao is None else ao)
    a, b = quad.uv_range
    inner = np.all((uv > a + 0.01) & (uv < b - 0.01), axis=-1)
    m = (image[..., 3] == 1.0) & inner
    assert m.sum() > 300
    np.testing.assert_allclose(image[m][:, :3], ref[m], rtol=1e-3, atol=1e-4 * float(ref[m].max()))


def test_parallax_and_normal_map_change_the_image(monkeypatch):
    """Sanity of the comparison above: with these maps, the three modes differ by far more than its
    tolerance (so a shader that ignored the height or normal map would fail it)."""
    quad = Quad()
    scene = scene_for(camera_towards(quad, CASES["oblique"]["direction"]))
    bark = smooth_bark()
    images = {mode: render(monkeypatch, quad, scene, bark, bark_shader=mode) for mode in ("lambert", "normal", "parallax")}
    m = images["parallax"][..., 3] == 1.0
    scale = float(images["lambert"][m][:, :3].max())
    for a, b in (("lambert", "normal"), ("normal", "parallax")):
        assert np.abs(images[a][m][:, :3] - images[b][m][:, :3]).max() > 0.05 * scale, (a, b)


def _edge_u(image, uv, row):
    """The u at which the luminance along ``row`` crosses half-way between its two plateaus."""
    y = image[row, :, :3] @ np.array([0.2126, 0.7152, 0.0722])
    cov = image[row, :, 3] == 1.0
    u = uv[row, :, 0]
    lo, hi = np.percentile(y[cov], 5), np.percentile(y[cov], 95)
    half = 0.5 * (lo + hi)
    idx = np.flatnonzero(cov[:-1] & cov[1:] & ((y[:-1] - half) * (y[1:] - half) < 0))
    assert len(idx) == 1, idx
    i = idx[0]
    f = (half - y[i]) / (y[i + 1] - y[i])
    return u[i] + f * (u[i + 1] - u[i]), abs(u[i + 1] - u[i])


@pytest.mark.parametrize("h", [1.0, 0.0, 0.75])
def test_parallax_shifts_raised_bark_towards_the_viewer(monkeypatch, h):
    """Albedo dark for u < 1/2 and bright beyond; a constant height h. Seen from the +u side, offset
    limiting reads uv' = uv + (h - 1/2) s v_ts.xy: the edge (uv' = 1/2) appears at u = 1/2 - (h - 1/2) s
    v_ts.x: a raised surface (h > 1/2) shows its texture displaced away from the viewer on the mesh
    plane (as a real relief above the plane would), a furrow towards it; h = 1/2 (mid-relief) does not
    move. The measured edge must lie on the predicted side, within a fifth of a pixel of the prediction."""
    quad = Quad(tilt_deg=0.0)
    uu, _ = texel_grid()
    albedo = np.where((uu < 0.5)[..., None], [0.05, 0.05, 0.05], [0.40, 0.35, 0.30]).astype(np.float32)
    cam = camera_towards(quad, quad.N + 1.0 * quad.T)   # the eye on the +u side, 45 degrees off the normal
    scene = scene_for(cam, sun=tuple(quad.N))
    row = SIZE // 2
    x, uv = quad.pixels(cam)
    edges = {}
    for height in (0.5, h):
        image = render(monkeypatch, quad, scene, flat_bark(height=height, albedo_map=albedo))
        edges[height], du = _edge_u(image, uv, row)
    assert abs(edges[0.5] - 0.5) < 0.2 * du                 # mid-relief: no shift
    V = np.asarray(cam.position) - x[row]
    V /= np.linalg.norm(V, axis=-1, keepdims=True)
    vx = float(np.mean(V @ quad.T))
    s = flat_bark().parallax_scale
    expected = 0.5 - (h - 0.5) * s * vx
    assert vx > 0.5
    assert np.sign(edges[h] - 0.5) == np.sign(0.5 - h)      # raised: edge moves to smaller u (away from the eye)
    assert abs(edges[h] - expected) < 0.2 * du, (edges[h], expected, du)


def test_flat_maps_reproduce_the_lambert_bark(monkeypatch):
    """A flat normal map, a constant albedo (the old constant bark albedo) and any constant height: the
    parallax and normal-mapped modes give the plain Lambert bark (bark_shader='lambert') and its
    closed form L = R / pi (E_sun max(N.l, 0) + pi L_sky AO)."""
    quad = Quad()
    scene = scene_for(camera_towards(quad, CASES["oblique"]["direction"]))
    R = np.array([0.20, 0.15, 0.11])
    bark = flat_bark(albedo=R, height=0.8)
    ao = (0.7, 0.75, 0.8)
    images = {mode: render(monkeypatch, quad, scene, bark, bark_shader=mode, ao=ao) for mode in ("lambert", "normal", "parallax")}
    m = images["lambert"][..., 3] == 1.0
    assert m.sum() > 300
    np.testing.assert_allclose(images["normal"][m], images["lambert"][m], rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(images["parallax"][m], images["lambert"][m], rtol=1e-5, atol=1e-7)
    l = scene.sun.unit_direction()
    closed = R / np.pi * (np.asarray(scene.sun_irradiance()) * max(float(quad.N @ l), 0.0)
                          + np.pi * np.asarray(scene.sky.radiance) * np.asarray(ao))
    np.testing.assert_allclose(images["lambert"][m][:, :3], np.broadcast_to(closed, (m.sum(), 3)), rtol=1e-5)


def test_flat_maps_on_a_tree_match_lambert_with_shadows(tree_scene_small):
    """The whole branch pass on a real tree (generated tangents, shadow map on): with flat maps the
    textured modes draw exactly the untextured Lambert bark."""
    scene = tree_scene_small
    bark = flat_bark(albedo=(0.20, 0.15, 0.11), height=0.3)
    out = {mode: render_scene(scene, camera="near", textures=uniform_textures(), bark_textures=bark,
                              options=RenderOptions(supersample=1, ao=False, draw_leaves=False, bark_shader=mode,
                                                    ground=False))       # the branches only (the ground has its own maps)
           for mode in ("lambert", "parallax")}
    m = out["lambert"][..., 3] == 1.0
    assert m.sum() > 100
    np.testing.assert_allclose(out["parallax"][m], out["lambert"][m], rtol=1e-5, atol=1e-7)


@pytest.fixture(scope="module")
def tree_scene_small():
    from scenes.catalogue import get_scene
    from tests.helpers import small

    return small(get_scene("tree-dense-ci"), "near", 64)


def test_bad_bark_shader_and_textures(monkeypatch):
    quad = Quad()
    scene = scene_for(camera_towards(quad, quad.N))
    with pytest.raises(CanopyError, match="bark_shader 'phong'"):
        render(monkeypatch, quad, scene, smooth_bark(), bark_shader="phong")
    bad = smooth_bark()
    bad.albedo[3, 4, 1] = np.nan
    with pytest.raises(CanopyError, match="NaN") as err:
        render(monkeypatch, quad, scene, bad)
    assert "\n" not in str(err.value)
