"""reference.leaf: the leaf as a closed Mitsuba volume, against independent solutions.

* the mesh: watertight (every edge of the position-welded mesh in exactly two triangles, once in each
  direction), outward (front faces up, back faces down, positive signed volume) and its volume equal
  to the integral of the thickness map over the alpha mask (a texel sum, independent of the mesh);
* the flat leaf: a big uniform square, smooth faces, measured with reference.slab's reciprocity
  trick, agrees with ``reference.slab.slab_rt`` (Mitsuba's ``cube`` path) and with adding-doubling
  (``iadpython``) for the same sigma, thickness and ior, grey (volpath) and per RGB channel
  (volpathmis);
* masked-out texels: holes in the mesh, whose pixels show exactly the background, in both camera
  views, in texture layout, tiled or not;
* the procedural heights are leaf_geometry's (and the normal-map integration recovers them);
* the ray-offset bias that makes render_volume_leaf tile, and tiles assembling into the one-piece image.
"""

from __future__ import annotations

import numpy as np
import pytest

from scenes.textures import LeafTextureSet


def flat_textures(rows, cols, *, thickness=0.17, size_mm=(60.0, 60.0), alpha=None, name="flat"):
    a = np.ones((rows, cols), np.float32) if alpha is None else np.asarray(alpha, np.float32)
    albedo = np.zeros((rows, cols, 4), np.float32)
    albedo[..., :3] = 0.1
    albedo[..., 3] = a
    normal = np.zeros((rows, cols, 3), np.float32)
    normal[..., 2] = 1.0
    th = np.where(a > 0, thickness, 0.0).astype(np.float32)
    return LeafTextureSet(albedo=albedo, normal=normal, thickness=th,
                          translucency=np.full((rows, cols, 3), 0.1, np.float32), name=name,
                          size_mm=size_mm).validate()


def edge_check(mesh):
    """(min, max) triangles per undirected edge and max uses of a directed edge, on the mesh welded
    by vertex position (front, back and wall vertices are separate copies of the same corners)."""
    _, inv = np.unique(mesh.positions, axis=0, return_inverse=True)
    t = inv.reshape(-1)[mesh.indices]
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    _, per_edge = np.unique(np.sort(e, axis=1), axis=0, return_counts=True)
    _, per_directed = np.unique(e, axis=0, return_counts=True)
    return int(per_edge.min()), int(per_edge.max()), int(per_directed.max())


def signed_volume(mesh):
    p = mesh.positions.astype(np.float64)
    a, b, c = (p[mesh.indices[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def face_normals(mesh):
    p = mesh.positions.astype(np.float64)
    a, b, c = (p[mesh.indices[:, k]] for k in range(3))
    return np.cross(b - a, c - a)


@pytest.fixture(scope="module")
def broadleaf():
    from scenes.textures import generate_leaf_textures

    return generate_leaf_textures(seed=1, resolution=256, species="broadleaf")


@pytest.mark.parametrize("grid", [128, (100, 75)])
def test_mesh_is_watertight_outward_and_holds_the_thickness(broadleaf, grid):
    from reference.leaf import volume_leaf_mesh

    mesh = volume_leaf_mesh(broadleaf, grid=grid)
    assert edge_check(mesh) == (2, 2, 1)
    w, length = broadleaf.size_mm
    rows, cols = broadleaf.resolution
    inside = broadleaf.alpha >= 0.5
    expected = float((broadleaf.thickness.astype(np.float64) * inside).sum()) * (w / cols) * (length / rows)
    vol = signed_volume(mesh)
    assert vol > 0
    # the cell outline differs from the texel outline by about half a cell along the perimeter
    assert abs(vol - expected) < 0.01 * expected, (vol, expected)
    n = face_normals(mesh)
    area = 0.5 * np.linalg.norm(n, axis=1)
    assert area.min() > 0
    # outward: the front faces point up (+z), and the footprint of the front equals the mask's area
    up = n[:, 2] > 0
    footprint = 0.5 * n[up, 2].sum()
    assert abs(footprint - inside.sum() * (w / cols) * (length / rows)) < 0.01 * footprint
    assert abs(0.5 * n[n[:, 2] < 0, 2].sum() + footprint) < 1e-6 * footprint  # back = -front footprint
    p = mesh.positions
    assert p[:, 0].min() >= -0.5 * w - 1e-4 and p[:, 0].max() <= 0.5 * w + 1e-4
    assert p[:, 1].min() >= -0.5 * length - 1e-4 and p[:, 1].max() <= 0.5 * length + 1e-4
    # shading normals agree with the outward side of their faces
    assert np.all(np.einsum("ij,ij->i", mesh.normals[mesh.indices[:, 0]], n) > 0)


def test_procedural_heights_are_the_generator_geometry(broadleaf):
    """The volume's surfaces are leaf_geometry's front/back heights (veins as relief), and the
    normal-map fallback for loaded sets recovers the same front surface."""
    from reference.leaf import volume_leaf_heights, volume_leaf_mesh
    from scenes.textures import leaf_geometry

    geo = leaf_geometry(seed=1, resolution=256, species="broadleaf")
    f, b, source = volume_leaf_heights(broadleaf)
    assert source == "procedural"
    np.testing.assert_array_equal(f, geo.front_height)
    np.testing.assert_array_equal(b, geo.back_height)
    fn, bn, source = volume_leaf_heights(broadleaf, "normal map")
    assert source == "normal map"
    inside = broadleaf.alpha >= 0.5
    err = (fn - f)[inside]
    err -= err.mean()
    assert np.std(err) < 0.03 * np.ptp(f[inside]), (np.std(err), np.ptp(f[inside]))
    np.testing.assert_allclose((fn + bn)[inside], broadleaf.thickness[inside], atol=1e-6)
    # grid = the texture: a front vertex of a corner surrounded by 4 leaf texels is their mean height
    mesh = volume_leaf_mesh(broadleaf, grid=256)
    rows, cols = broadleaf.resolution
    w, length = broadleaf.size_mm
    i, j = 128, 128
    assert inside[i - 1:i + 1, j - 1:j + 1].all()
    x, y = -0.5 * w + j * w / cols, 0.5 * length - i * length / rows
    top = mesh.positions[(np.abs(mesh.positions[:, 0] - x) < 1e-4) & (np.abs(mesh.positions[:, 1] - y) < 1e-4)]
    assert abs(top[:, 2].max() - geo.front_height[i - 1:i + 1, j - 1:j + 1].mean()) < 1e-5
    assert abs(top[:, 2].min() + geo.back_height[i - 1:i + 1, j - 1:j + 1].mean()) < 1e-5


def test_corner_touching_cells_stay_manifold():
    from reference.leaf import volume_leaf_mesh

    rng = np.random.default_rng(3)
    alpha = (rng.random((24, 24)) > 0.5).astype(np.float32)  # many diagonal contacts
    ts = flat_textures(24, 24, alpha=alpha, size_mm=(24.0, 24.0), name="noise")
    mesh = volume_leaf_mesh(ts, grid=24, heights="symmetric")
    assert edge_check(mesh) == (2, 2, 1)
    vol = signed_volume(mesh)
    assert vol >= 0.17 * alpha.sum() - 1e-3  # the diagonal fill only adds cells


def _reciprocity_rt(shapes, *, spp, batches, seed, meter_xy=(0.0, 0.0)):
    """reference.slab's measurement with its ``cube`` replaced by ``shapes``: R in red, T in green."""
    import mitsuba as mi

    from reference.slab import slab_scene_dict

    d = slab_scene_dict(1.0, 1.0, 0.17, 1.48, spp=spp)
    del d["slab"]
    d["sensor"]["origin"] = [float(meter_xy[0]), float(meter_xy[1]), 1.0]
    d.update(shapes)
    scene = mi.load_dict(d)
    vals = np.array([np.asarray(mi.render(scene, spp=spp, seed=seed * 1000003 + b), np.float64).reshape(-1)[:3]
                     for b in range(batches)])
    return vals.mean(0), vals.std(0, ddof=1) / np.sqrt(batches)


def test_flat_leaf_volume_matches_the_slab(mitsuba_variant):
    """Grey medium (510 nm transport coefficients, volpath): the mesh path agrees with slab_rt's cube
    and with adding-doubling."""
    iad = pytest.importorskip("iadpython")
    from reference.leaf import volume_integrator, volume_leaf_shapes
    from reference.slab import slab_rt
    from scenes.leaf_material import leaf_material

    mat = leaf_material("broadleaf")
    sa, ss = (float(v) for v in mat.coefficients("510nm", model="transport"))
    d = mat.thickness_mm
    assert volume_integrator(mat, mode="510nm")["type"] == "volpath"
    ts = flat_textures(8, 8, thickness=d)
    shapes = volume_leaf_shapes(ts, mat, grid=8, heights="symmetric", mode="510nm", front_roughness=0.0,
                                back_roughness=0.0)
    (R, T, _), (Re, Te, _) = _reciprocity_rt(shapes, spp=1 << 12, batches=16, seed=11)
    g = mat.phase_g("transport")
    ref = slab_rt(sa, ss, d, mat.ior, g, spp=1 << 16, seed=12)
    s = iad.Sample(a=ss / (sa + ss), b=(sa + ss) * d, g=g, n=mat.ior, n_above=1.0, n_below=1.0, quad_pts=32)
    R_ad, T_ad = (float(v) for v in s.rt()[:2])
    assert abs(R - ref.R) < 4 * np.hypot(Re, ref.R_err) and abs(T - ref.T) < 4 * np.hypot(Te, ref.T_err), (R, T, ref)
    assert abs(R - R_ad) < 4 * Re + 5e-4 and abs(T - T_ad) < 4 * Te + 5e-4, (R, T, R_ad, T_ad)
    assert 0 < Re < 0.003 and 0 < Te < 0.003


def test_flat_leaf_volume_rgb_matches_adding_doubling(mitsuba_variant):
    """Chromatic medium (RGB transport coefficients, volpathmis, sigma_t given through ``scale``): each
    channel's R and T agree with adding-doubling; R from a white upper hemisphere, T from a white
    lower one."""
    iad = pytest.importorskip("iadpython")
    import mitsuba as mi

    from reference.leaf import volume_integrator, volume_leaf_shapes
    from reference.slab import slab_scene_dict
    from scenes.leaf_material import leaf_material

    mat = leaf_material("broadleaf")
    sa, ss = mat.coefficients("rgb", model="transport")
    d = mat.thickness_mm
    ts = flat_textures(8, 8, thickness=d)
    integrator = volume_integrator(mat)
    assert integrator["type"] == "volpathmis"
    out = {}
    for which, channel in (("R", 0), ("T", 1)):
        scene = slab_scene_dict(1.0, 1.0, d, mat.ior, spp=1 << 11)
        del scene["slab"]
        env = np.zeros((512, 1024, 3), np.float32)
        env[(slice(None, 256) if channel == 0 else slice(256, None))] = 1.0
        scene["env"]["bitmap"] = mi.Bitmap(env)
        scene["integrator"] = integrator
        scene.update(volume_leaf_shapes(ts, mat, grid=8, heights="symmetric", front_roughness=0.0, back_roughness=0.0))
        sc = mi.load_dict(scene)
        vals = np.array([np.asarray(mi.render(sc, spp=1 << 11, seed=21 + b), np.float64).reshape(-1)[:3]
                         for b in range(8)])
        out[which] = (vals.mean(0), vals.std(0, ddof=1) / np.sqrt(8))
    for k in range(3):
        s = iad.Sample(a=ss[k] / (sa[k] + ss[k]), b=(sa[k] + ss[k]) * d, g=mat.phase_g("transport"), n=mat.ior, n_above=1.0,
                       n_below=1.0, quad_pts=32)
        R_ad, T_ad = (float(v) for v in s.rt()[:2])
        (R, Re), (T, Te) = (out["R"][0][k], out["R"][1][k]), (out["T"][0][k], out["T"][1][k])
        assert abs(R - R_ad) < 4 * Re + 1e-3 and abs(T - T_ad) < 4 * Te + 1e-3, ("RGB"[k], R, Re, R_ad, T, Te, T_ad)


def test_ray_offset_bias_grows_away_from_the_origin(mitsuba_variant):
    """Why render_volume_leaf tiles (reference.leaf docstring): the same flat leaf measured 55 mm from
    the origin transmits several per cent more than at the origin (7 % with the default medium); 4 mm away
    (inside a default tile)
    the difference is within about 1 %. Common random numbers make the comparison sharp."""
    from reference.leaf import volume_leaf_shapes
    from scenes.leaf_material import leaf_material

    mat = leaf_material("broadleaf")
    ts = flat_textures(8, 8, thickness=mat.thickness_mm, size_mm=(90.0, 120.0))
    shapes = volume_leaf_shapes(ts, mat, grid=8, heights="symmetric", mode="510nm", front_roughness=0.0,
                                back_roughness=0.0)
    (R0, T0, _), _ = _reciprocity_rt(shapes, spp=1 << 11, batches=8, seed=5, meter_xy=(0.0, 0.0))
    (R4, T4, _), _ = _reciprocity_rt(shapes, spp=1 << 11, batches=8, seed=5, meter_xy=(0.0, 4.0))
    (R55, T55, _), _ = _reciprocity_rt(shapes, spp=1 << 11, batches=8, seed=5, meter_xy=(0.0, 55.0))
    # measured with the forward-peaked medium (HG g = 0.9): T55 / T0 = 1.069, R55 / R0 = 0.988
    assert T55 / T0 > 1.04 and R55 / R0 < 0.993, (T55 / T0, R55 / R0)
    assert abs(T4 / T0 - 1) < 0.012 and abs(R4 / R0 - 1) < 0.008, (T4 / T0, R4 / R0)


def test_tiled_render_agrees_with_one_piece(mitsuba_variant):
    """Tiles (moved to the origin, 5 x 4 pixels, not dividing the image) assemble into the image of
    a single render: a small leaf near the origin, where the ray-offset bias is negligible either way."""
    from reference.leaf import render_volume_leaf

    rows, cols = 18, 14
    yy, xx = np.mgrid[0:rows, 0:cols]
    alpha = ((((yy - 8.5) / 8.0) ** 2 + ((xx - 6.5) / 6.0) ** 2) <= 1.0).astype(np.float32)
    ts = flat_textures(rows, cols, alpha=alpha, size_mm=(3.5, 4.5), name="ellipse")
    kw = dict(sun_direction=(0.2, -0.3, -1.0), width=cols, height=rows, spp=128, grid=(rows, cols),
              heights="symmetric", camera="orthographic-front")
    m1, v1 = render_volume_leaf(ts, "broadleaf", tile_mm=None, seed=1, **kw)
    m2, v2 = render_volume_leaf(ts, "broadleaf", tile_mm=1.25, seed=2, **kw)
    inside = alpha >= 0.5
    np.testing.assert_array_equal(m2[~inside], 0.0)
    assert np.all(m2[inside] > 0)
    z = (m1 - m2)[inside] / np.sqrt(v1[inside] + v2[inside] + 1e-30)
    assert abs(z.mean()) < 0.25 and np.mean(np.abs(z) > 4) < 0.01, (z.mean(), np.abs(z).max())
    # the tiles meet without seams: large-region means agree within their errors
    for sl in (np.s_[:9], np.s_[9:]):
        a, b = m1[sl][inside[sl]].mean(0), m2[sl][inside[sl]].mean(0)
        err = np.sqrt(v1[sl][inside[sl]].sum(0) + v2[sl][inside[sl]].sum(0)) / inside[sl].sum()
        assert np.all(np.abs(a - b) < 4 * err), (a, b, err)


@pytest.mark.parametrize("tile_mm", [None, 16.0])
def test_masked_texels_are_holes_showing_the_background(mitsuba_variant, tile_mm):
    from reference.leaf import render_volume_leaf

    rows, cols = 24, 16
    alpha = np.zeros((rows, cols), np.float32)
    alpha[2:10, 2:7] = 1.0        # upper-left lobe (v near 1, u small): asymmetric, tells the layout
    alpha[12:22, 5:14] = 0.8
    alpha[15:19, 8:11] = 0.0      # a hole inside the lower lobe
    alpha[12, 5] = 0.45           # below the threshold: out
    alpha[5, 7] = 0.55            # above: in
    ts = flat_textures(rows, cols, alpha=alpha, size_mm=(32.0, 48.0), name="holes")
    inside = alpha >= 0.5
    for camera, sun in (("orthographic-front", (0.3, 0.2, -1.0)), ("orthographic-back", (0.0, 0.4, 1.0))):
        mean, var = render_volume_leaf(ts, "broadleaf", sun_direction=sun, width=cols, height=rows, spp=16,
                                       camera=camera, grid=(rows, cols), background=1.0, tile_mm=tile_mm,
                                       batches=4)
        assert mean.shape == (rows, cols, 3) and var.shape == (rows, cols, 3)
        # a masked-out pixel is the background exactly: its rays meet no geometry
        np.testing.assert_allclose(mean[~inside], 1.0, rtol=0, atol=1e-6)
        np.testing.assert_allclose(var[~inside], 0.0, atol=1e-9)
        assert np.all(mean[inside] > 0)
        # and a leaf pixel is the leaf: with the sun off (a white furnace) it returns well under the
        # background (it absorbs most of the light: R + T ~ 0.2 in green)
        mean, _ = render_volume_leaf(ts, "broadleaf", sun_direction=sun, width=cols, height=rows, spp=16,
                                     camera=camera, grid=(rows, cols), background=1.0, sun_irradiance=0.0,
                                     tile_mm=tile_mm, batches=4)
        np.testing.assert_allclose(mean[~inside], 1.0, rtol=0, atol=1e-6)
        # (16 spp of the forward-peaked medium: single pixels are noisy, so the 90th percentile)
        assert np.quantile(mean[inside], 0.9) < 0.9 and mean[inside].mean() < 0.5, (camera, mean[inside].max())
