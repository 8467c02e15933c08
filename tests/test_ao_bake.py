"""The per-vertex AO bake (realtime.bake.ao) against closed forms.

* an unoccluded plane: AO = 1;
* a coaxial opaque disk of radius a at height h above a vertex: the cosine-weighted hemisphere
  fraction it blocks is sin^2 of its half-angle, a^2 / (a^2 + h^2) (Nusselt analogue), so
  AO = 1 - a^2 / (a^2 + h^2); a leaf of transmittance T instead: 1 - (1 - T) a^2 / (a^2 + h^2);
* a parallel leaf rectangle whose texture has an opaque, a translucent and a transparent region: the
  point-to-parallel-rectangle form factor (the corner formula of the configuration-factor catalogues,
  checked here against brute-force integration), which pins down the texture's u and v orientation;
* multi-bounce: the inside of a sphere of radius R with a polar cap cut away. Any two elements of a
  sphere's inner surface exchange the form factor dA / (4 pi R^2), so every inner point sees the hole
  with the fraction f = cap area / sphere area = (1 - cos theta0) / 2 and the wall with 1 - f. With
  wall albedo rho, bounce n gives AO_n = f * sum_{j<n} q^j = f (1 - q^n) / (1 - q), q = rho (1 - f),
  at every inner vertex (and a leaf sphere's outward hemisphere sees the open sky: AO = 1).

Single-vertex tolerances are 4 sigma of plain Monte Carlo, sqrt(p (1 - p) / N); the bake's stratified
(randomised Hammersley) directions do better than that.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from scenes.errors import CanopyError
from scenes.mesh import Mesh, merge_meshes
from scenes.textures import LeafTextureSet

ROOT = Path(__file__).resolve().parent.parent


# ----------------------------------------------------------------------------------------------------
# geometry


def empty_mesh() -> Mesh:
    return Mesh(positions=np.zeros((0, 3)), normals=np.zeros((0, 3)), uvs=np.zeros((0, 2)),
                indices=np.zeros((0, 3)), name="empty")


def grid(half: float, cells: int, *, y: float = 0.0, up: bool = True) -> Mesh:
    """A square in the plane y = ``y``, (-half..half)^2 in x and z, ``cells`` x ``cells`` quads, with
    uv = ((x + half) / 2 half, (z + half) / 2 half); normals +y (``up``) or -y."""
    xs = np.linspace(-half, half, cells + 1)
    x, z = np.meshgrid(xs, xs, indexing="ij")
    pos = np.stack([x.ravel(), np.full(x.size, y), z.ravel()], axis=1)
    uv = np.stack([(x.ravel() + half) / (2 * half), (z.ravel() + half) / (2 * half)], axis=1)
    n = cells + 1
    i, j = np.meshgrid(np.arange(cells), np.arange(cells), indexing="ij")
    a, b, c, d = (i * n + j).ravel(), ((i + 1) * n + j).ravel(), ((i + 1) * n + j + 1).ravel(), (i * n + j + 1).ravel()
    tris = np.concatenate([np.stack([a, d, c], 1), np.stack([a, c, b], 1)])  # counter-clockwise from +y
    if not up:
        tris = tris[:, ::-1]
    normal = np.tile([0.0, 1.0 if up else -1.0, 0.0], (len(pos), 1))
    return Mesh(positions=pos, normals=normal, uvs=uv, indices=tris, name="grid").validate()


def disk(radius: float, height: float, *, segments: int = 96, down: bool = True) -> Mesh:
    """A horizontal disk (regular polygon) centred on the y axis at y = ``height``."""
    t = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    pos = np.vstack([[0.0, height, 0.0], np.stack([radius * np.cos(t), np.full(segments, height),
                                                    radius * np.sin(t)], 1)])
    k = np.arange(segments)
    tris = np.stack([np.zeros(segments, int), 1 + (k + 1) % segments, 1 + k], 1)  # ccw from +y
    if down:
        tris = tris[:, ::-1]
    uv = np.concatenate([[[0.5, 0.5]], 0.5 + 0.5 * np.stack([np.cos(t), np.sin(t)], 1)])
    normal = np.tile([0.0, -1.0 if down else 1.0, 0.0], (segments + 1, 1))
    return Mesh(positions=pos, normals=normal, uvs=uv, indices=tris, name="disk").validate()


def polygon_disk_fraction(radius: float, height: float, segments: int = 96) -> float:
    """a^2 / (a^2 + h^2) for the disk of the polygon's area (the inscribed polygon is a bit smaller)."""
    a2 = radius ** 2 * segments / (2 * np.pi) * np.sin(2 * np.pi / segments)
    return a2 / (a2 + height ** 2)


def open_sphere(*, radius: float = 1.0, theta0_deg: float = 60.0, rings: int = 24, segments: int = 48):
    """The inner surface of a sphere with the cap theta < theta0 (around +y) removed; normals inward.

    Returns the mesh and the boolean mask of the rim ring's vertices."""
    theta0 = np.radians(theta0_deg)
    thetas = np.linspace(theta0, np.pi, rings + 1)[:-1]
    phi = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    th, ph = np.meshgrid(thetas, phi, indexing="ij")
    ring = np.stack([np.sin(th) * np.cos(ph), np.cos(th), np.sin(th) * np.sin(ph)], -1).reshape(-1, 3)
    pos = np.vstack([radius * ring, [[0.0, -radius, 0.0]]])
    pole = len(pos) - 1
    tris = []
    for r in range(rings - 1):
        for s in range(segments):
            a, b = r * segments + s, r * segments + (s + 1) % segments
            c, d = a + segments, b + segments
            tris += [[a, b, d], [a, d, c]]
    last = (rings - 1) * segments
    tris += [[last + s, last + (s + 1) % segments, pole] for s in range(segments)]
    normals = -pos / radius
    uv = np.full((len(pos), 2), 0.5)
    rim = np.zeros(len(pos), bool)
    rim[:segments] = True
    return Mesh(positions=pos, normals=normals, uvs=uv, indices=np.array(tris), name="sphere").validate(), rim


def textures(*, translucency=(0.2, 0.3, 0.1), alpha=1.0, albedo=(0.3, 0.4, 0.2), back_albedo=None,
             back_translucency=None, n: int = 8) -> LeafTextureSet:
    def rgb(value):
        return np.broadcast_to(np.asarray(value, np.float32), (n, n, 3)).copy()

    def rgba(value):
        return np.concatenate([rgb(value), np.broadcast_to(np.asarray(alpha, np.float32), (n, n))[..., None]],
                              axis=-1).astype(np.float32)

    return LeafTextureSet(albedo=rgba(albedo), normal=rgb((0.0, 0.0, 1.0)),
                          thickness=np.full((n, n), 0.2, np.float32), translucency=rgb(translucency),
                          back_albedo=None if back_albedo is None else rgba(back_albedo),
                          back_translucency=None if back_translucency is None else rgb(back_translucency),
                          name="test")


def centre_vertex(mesh: Mesh, point=(0.0, 0.0, 0.0)) -> int:
    i = int(np.argmin(np.linalg.norm(mesh.positions - np.asarray(point, np.float32), axis=1)))
    assert np.allclose(mesh.positions[i], point, atol=1e-6)
    return i


def mc_tolerance(p: float, rays: int, k: float = 4.0) -> float:
    return k * np.sqrt(max(p * (1 - p), 0.01) / rays)


# ----------------------------------------------------------------------------------------------------
# direct sky term


def test_unoccluded_plane_is_one(mitsuba_variant):
    from realtime.bake.ao import bake_ao

    plane = grid(10.0, 4)
    for bounces in (1, 2):
        ao_b, ao_l = bake_ao(plane, empty_mesh(), None, rays=64, bounces=bounces)
        assert ao_b.shape == (plane.vertex_count, 3) and ao_b.dtype == np.float32 and ao_l.shape == (0, 3)
        np.testing.assert_array_equal(ao_b, 1.0)


def test_opaque_disk_on_axis(mitsuba_variant):
    from realtime.bake.ao import bake_ao

    a, h, rays = 1.0, 2.0, 16384
    plane = grid(4.0, 4)
    ao_b, _ = bake_ao(merge_meshes([plane, disk(a, h)]), empty_mesh(), None, rays=rays, bounces=1)
    blocked = polygon_disk_fraction(a, h)
    assert abs(blocked - a * a / (a * a + h * h)) < 1e-3
    got = ao_b[centre_vertex(plane)]
    np.testing.assert_allclose(got, 1.0 - blocked, atol=mc_tolerance(blocked, rays))
    assert np.ptp(got) == 0.0  # grey occluder: grey AO


@pytest.mark.parametrize("down", [True, False], ids=["front-facing", "back-facing"])
def test_translucent_leaf_disk_on_axis(mitsuba_variant, down):
    """The side the ray meets picks the map: light leaves the leaf towards the vertex on that side."""
    from realtime.bake.ao import bake_ao

    a, h, rays = 1.0, 2.0, 16384
    front_t, back_t = np.array([0.1, 0.3, 0.5]), np.array([0.6, 0.45, 0.05])
    plane = grid(4.0, 4)
    tex = textures(translucency=front_t, back_translucency=back_t, albedo=(0.2, 0.2, 0.2))
    ao_b, ao_l = bake_ao(plane, disk(a, h, down=down), tex, rays=rays, bounces=1)
    t = front_t if down else back_t
    blocked = polygon_disk_fraction(a, h)
    np.testing.assert_allclose(ao_b[centre_vertex(plane)], 1.0 - (1.0 - t) * blocked,
                               atol=mc_tolerance(blocked, rays))
    # the leaf's own vertices: the hemisphere facing away from the plane is open
    assert ao_l.shape == (97, 3) and np.all(ao_l <= 1.0) and np.all(ao_l >= 0.5)


def test_alpha_zero_leaf_lets_everything_through(mitsuba_variant):
    from realtime.bake.ao import bake_ao, bake_ao_detail

    plane = grid(4.0, 4)
    tex = textures(translucency=(0.0, 0.0, 0.0), alpha=0.0)
    ao_b, ao_l = bake_ao(plane, disk(1.0, 2.0), tex, rays=256, bounces=2)
    np.testing.assert_array_equal(ao_b, 1.0)
    detail = bake_ao_detail(plane, disk(1.0, 2.0), tex, rays=256, bounces=1)
    np.testing.assert_array_equal(detail.leaves_back, 1.0)   # the leaf's upper hemisphere: open sky
    assert np.all(detail.leaves_front < 0.5)                 # its lower one: the big plane below


def corner_form_factor(x: float, z: float, h: float) -> float:
    """Form factor from a point (normal towards the rectangle) to the parallel rectangle [0, x] x [0, z]
    at distance h, signed by the quadrant (for inclusion-exclusion)."""
    A, B = abs(x) / h, abs(z) / h
    sa, sb = np.sqrt(1 + A * A), np.sqrt(1 + B * B)
    f = (A / sa * np.arctan(B / sa) + B / sb * np.arctan(A / sb)) / (2 * np.pi)
    return float(np.sign(x) * np.sign(z) * f)


def rectangle_form_factor(x0: float, x1: float, z0: float, z1: float, h: float) -> float:
    """Form factor from the origin to the parallel rectangle [x0, x1] x [z0, z1] at height h."""
    return (corner_form_factor(x1, z1, h) - corner_form_factor(x0, z1, h) - corner_form_factor(x1, z0, h)
            + corner_form_factor(x0, z0, h))


def test_corner_form_factor_formula():
    """The closed form against a brute-force cosine-weighted integral (independent check)."""
    rng = np.random.default_rng(1)
    u = rng.random((2, 400_000))
    r, phi = np.sqrt(u[0]), 2 * np.pi * u[1]
    dx, dz, dy = r * np.cos(phi), r * np.sin(phi), np.sqrt(1 - r * r)
    x, z = dx / dy * 1.0, dz / dy * 1.0  # where the ray meets the plane at height 1
    mc = np.mean((x > -0.5) & (x < 1.5) & (z > -1.0) & (z < 2.0))
    assert abs(rectangle_form_factor(-0.5, 1.5, -1.0, 2.0, 1.0) - mc) < 4 * np.sqrt(mc * (1 - mc) / u.shape[1])


@pytest.mark.parametrize("vertex", [(0.5, 0.0, 1.0), (-1.0, 0.0, -0.5)])
def test_leaf_texture_orientation(mitsuba_variant, vertex):
    """A 4 m leaf square 1 m above the plane: texels with v >= 0.5 (image rows of the top half) are leaf,
    opaque where u >= 0.5 and with transmittance 0.5 where u < 0.5; v < 0.5 is an alpha hole. With
    uv = ((x + 2) / 4, (z + 2) / 4) the leaf covers z >= 0, opaque for x >= 0, half for x < 0."""
    from realtime.bake.ao import bake_ao

    n = 8
    tex = textures(translucency=(0.0, 0.0, 0.0), albedo=(0.1, 0.1, 0.1), n=n)
    tex.albedo[n // 2:, :, 3] = 0.0                 # bottom image rows = v < 0.5: hole
    tex.back_albedo[n // 2:, :, 3] = 0.0
    tex.translucency[:, : n // 2] = 0.5            # left image columns = u < 0.5
    tex.back_translucency[:, : n // 2] = 0.5
    leaf = grid(2.0, 2, y=1.0, up=False)
    plane = grid(2.0, 8)  # 0.5 m spacing
    rays = 16384
    ao_b, _ = bake_ao(plane, leaf, tex, rays=rays, bounces=1)
    vx, _, vz = vertex
    opaque = rectangle_form_factor(0.0 - vx, 2.0 - vx, 0.0 - vz, 2.0 - vz, 1.0)
    half = rectangle_form_factor(-2.0 - vx, 0.0 - vx, 0.0 - vz, 2.0 - vz, 1.0)
    expected = 1.0 - opaque - 0.5 * half
    # the mirrored textures would give clearly different values
    flipped_v = 1.0 - rectangle_form_factor(-vx, 2 - vx, -2 - vz, -vz, 1.0) - 0.5 * rectangle_form_factor(
        -2 - vx, -vx, -2 - vz, -vz, 1.0)
    flipped_u = 1.0 - rectangle_form_factor(-2 - vx, -vx, -vz, 2 - vz, 1.0) - 0.5 * rectangle_form_factor(
        -vx, 2 - vx, -vz, 2 - vz, 1.0)
    tol = mc_tolerance(opaque + half, rays)
    assert min(abs(flipped_v - expected), abs(flipped_u - expected)) > 3 * tol
    np.testing.assert_allclose(ao_b[centre_vertex(plane, vertex)], expected, atol=tol)


# ----------------------------------------------------------------------------------------------------
# multiple bounces


def sphere_closed_form(f: float, rho: float, bounces: int) -> float:
    q = rho * (1.0 - f)
    return f * (1.0 - q ** bounces) / (1.0 - q)


def test_open_sphere_bark_bounces(mitsuba_variant):
    from realtime.bake.ao import bake_ao

    sphere, rim = open_sphere()
    rho, f = 0.5, (1.0 - np.cos(np.radians(60.0))) / 2.0
    previous = None
    for bounces in (1, 2, 3):
        ao_b, _ = bake_ao(sphere, empty_mesh(), None, rays=256, bounces=bounces, bark_albedo=rho, seed=3)
        inner = ao_b[~rim]
        expected = sphere_closed_form(f, rho, bounces)
        # the mean over ~1100 vertices (tessellation error about 0.3 %), and each vertex within 4 sigma
        np.testing.assert_allclose(inner.mean(axis=0), expected, rtol=0.015)
        assert np.mean(np.abs(inner - expected) < mc_tolerance(f, 256)) > 0.99
        if previous is not None:  # same rays every bounce: AO never decreases
            assert np.all(ao_b >= previous - 1e-6)
        previous = ao_b
    # the three bounces are far apart compared with the tolerances
    assert sphere_closed_form(f, rho, 2) - sphere_closed_form(f, rho, 1) > 0.09


def test_open_sphere_leaf_bounces_use_the_side_hit(mitsuba_variant):
    """A leaf sphere (front = inside, opaque, no transmission): the inside reflects with the FRONT
    albedo and the FRONT hemisphere's AO; the outward (back) hemisphere is open sky."""
    from realtime.bake.ao import bake_ao_detail

    sphere, rim = open_sphere()
    rho, f = 0.6, (1.0 - np.cos(np.radians(60.0))) / 2.0
    tex = textures(translucency=(0.0, 0.0, 0.0), albedo=(rho, rho, 0.2), back_albedo=(0.05, 0.05, 0.05))
    for bounces in (1, 2):
        d = bake_ao_detail(empty_mesh(), sphere, tex, rays=512, bounces=bounces)
        np.testing.assert_array_equal(d.leaves_back, 1.0)
        inner = d.leaves_front[~rim]
        np.testing.assert_allclose(inner.mean(axis=0)[:2], sphere_closed_form(f, rho, bounces), rtol=0.015)
        np.testing.assert_allclose(inner.mean(axis=0)[2], sphere_closed_form(f, 0.2, bounces), rtol=0.015)
        np.testing.assert_allclose(d.leaves, 0.5 * (d.leaves_front + d.leaves_back))


def test_tree_bounces_monotone_and_bounded(mitsuba_variant):
    """A real tree (tree-dense-ci, procedural leaves): AO in [0, 1] (albedo + translucency <= 1), never
    lower with more bounces, greener than red/blue inside the crown (leaves transmit green)."""
    from realtime.bake.ao import bake_ao
    from scenes.assets import load_tree
    from scenes.textures import generate_leaf_textures

    tree = load_tree("tree-dense-ci")
    tex = generate_leaf_textures(species=tree.leaf_texture, resolution=64)
    one = bake_ao(tree.branches, tree.leaves, tex, rays=16, bounces=1)
    two = bake_ao(tree.branches, tree.leaves, tex, rays=16, bounces=2)
    for a, b in zip(one, two):
        assert np.all(a >= 0.0) and np.all(b <= 1.0 + 1e-6)
        assert np.all(b >= a - 1e-6)
        assert b.mean() > a.mean()
    leaves = one[1]
    dark = leaves.mean(axis=1) < np.quantile(leaves.mean(axis=1), 0.25)
    assert np.mean(leaves[dark, 1] > leaves[dark, 0]) > 0.9


# ----------------------------------------------------------------------------------------------------
# determinism, progress, errors


def test_deterministic_for_a_seed_and_chunking(mitsuba_variant):
    from realtime.bake.ao import bake_ao

    plane, leaf = grid(4.0, 4), disk(1.0, 1.0)
    tex = textures()
    a = bake_ao(plane, leaf, tex, rays=64, bounces=2, seed=7)
    b = bake_ao(plane, leaf, tex, rays=64, bounces=2, seed=7, chunk_rays=100)
    c = bake_ao(plane, leaf, tex, rays=64, bounces=2, seed=8)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[0], c[0])


def test_progress_counts_all_rays(mitsuba_variant):
    from realtime.bake.ao import bake_ao

    calls = []
    plane, leaf = grid(4.0, 2), disk(1.0, 1.0, segments=8)
    bake_ao(plane, leaf, textures(), rays=10, bounces=2, chunk_rays=50, progress=lambda d, t: calls.append((d, t)))
    total = 2 * (plane.vertex_count * 10 + leaf.vertex_count * 2 * 5)
    assert calls[-1] == (total, total)
    assert all(t == total for _, t in calls) and [d for d, _ in calls] == sorted(d for d, _ in calls)


def test_bad_input(mitsuba_variant):
    from realtime.bake.ao import bake_ao

    plane = grid(1.0, 1)
    with pytest.raises(CanopyError, match="textures"):
        bake_ao(plane, disk(1.0, 1.0), None)
    for kw in ({"rays": 0}, {"bounces": 0}, {"bark_albedo": 1.5}, {"seed": -1}):
        with pytest.raises(CanopyError):
            bake_ao(plane, empty_mesh(), None, **kw)


def test_needs_a_variant():
    """Without a variant set (a fresh interpreter) the bake says what to call."""
    code = ("from reference.variant import configure_llvm; configure_llvm()\n"
            "import numpy as np\n"
            "from scenes.errors import CanopyError\nfrom scenes.mesh import Mesh\n"
            "from realtime.bake.ao import bake_ao\n"
            "m = Mesh(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2)), np.zeros((0, 3)))\n"
            "try:\n    bake_ao(m, m, None)\nexcept CanopyError as e:\n    print('ERR', e)\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert "ERR" in out.stdout and "scenes.mitsuba_variant.activate_variant()" in out.stdout, out.stderr


# ----------------------------------------------------------------------------------------------------
# the ground as a reflecting occluder


def test_ground_under_an_opaque_disk(mitsuba_variant):
    """The ground's own vertices are ray sources: under a coaxial opaque disk, AO = 1 - a^2 / (a^2 + h^2)."""
    from realtime.bake.ao import bake_ao_detail

    a, h, rays = 1.0, 2.0, 16384
    ground = grid(4.0, 4)
    bake = bake_ao_detail(disk(a, h), empty_mesh(), None, rays=rays, bounces=1, ground=ground)
    blocked = polygon_disk_fraction(a, h)
    np.testing.assert_allclose(bake.ground[centre_vertex(ground)], 1.0 - blocked, atol=mc_tolerance(blocked, rays))
    assert bake.ground.shape == (ground.vertex_count, 3)


def test_ground_reflects_onto_a_downward_face(mitsuba_variant):
    """A small downward plate at height h over a ground square of half-size H: one bounce sees the sky
    only past the ground's edge, 1 - F (F: the point-to-square form factor); the second bounce adds
    rho_g F times the ground's own AO, which the small plate barely lowers (F_plate < 0.3 %)."""
    from realtime.bake.ao import bake_ao_detail

    h, half, rho, rays = 1.0, 2.0, np.array([0.3, 0.2, 0.1]), 16384
    plate = disk(0.05, h, segments=16)
    ground = grid(half, 16)
    f = rectangle_form_factor(-half, half, -half, half, h)
    one = bake_ao_detail(plate, empty_mesh(), None, rays=rays, bounces=1, ground=ground, ground_albedo=rho)
    two = bake_ao_detail(plate, empty_mesh(), None, rays=rays, bounces=2, ground=ground, ground_albedo=rho)
    c = centre_vertex(plate, (0.0, h, 0.0))
    np.testing.assert_allclose(one.branches[c], 1.0 - f, atol=mc_tolerance(f, rays))
    g_mean = float(one.ground.mean())    # close to 1; the estimator uses the interpolated ground AO
    assert 0.99 < g_mean <= 1.0
    np.testing.assert_allclose(two.branches[c], 1.0 - f + rho * f * g_mean, atol=mc_tolerance(f, rays) + 0.01)
    # without the ground the plate's downward hemisphere is open sky
    none = bake_ao_detail(plate, empty_mesh(), None, rays=64, bounces=1)
    np.testing.assert_array_equal(none.branches, 1.0)
    assert none.ground.shape == (0, 3)


def test_ground_albedo_checked(mitsuba_variant):
    from realtime.bake.ao import bake_ao_detail

    with pytest.raises(CanopyError, match="ground_albedo"):
        bake_ao_detail(disk(1.0, 1.0), empty_mesh(), None, rays=4, ground=grid(2.0, 2), ground_albedo=1.2)
