"""The ground's AO under many instances (realtime.bake.ground_ao): each instance's baked patch carried to
the ground through the inverse instance transform, faded at the patch edge, and multiplied."""

import numpy as np

from realtime.bake.ground_ao import FADE, instanced_ground_ao


def _patch(half=3.0, n=12):
    t = np.linspace(-half, half, n + 1)
    xx, zz = np.meshgrid(t, t)                       # row = z, column = x (scenes.ground.ground_mesh)
    pos = np.stack([xx, np.zeros_like(xx), zz], -1).reshape(-1, 3)
    return pos


def _f(x, z):
    """A patch AO that bilinear interpolation reproduces exactly (linear in x and z)."""
    v = 0.5 + 0.04 * x + 0.02 * z
    return np.stack([v, 0.9 * v, 0.8 * v], -1)


def _instance(tx, tz, deg, s=1.0):
    c, sn = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    m = np.eye(4)
    m[:3, :3] = s * np.array([[c, 0, sn], [0, 1, 0], [-sn, 0, c]])
    m[:3, 3] = (tx, 0.0, tz)
    return m


def test_one_instance_samples_its_patch_through_the_inverse_transform():
    patch = _patch()
    ao_patch = _f(patch[:, 0], patch[:, 2])
    m = _instance(10.0, -4.0, 90.0, s=1.5)
    rng = np.random.default_rng(3)
    local = np.c_[rng.uniform(-2.0, 2.0, (200, 1)), np.zeros((200, 1)), rng.uniform(-2.0, 2.0, (200, 1))]
    world = (np.c_[local, np.ones(200)] @ m.T)[:, :3]
    got = instanced_ground_ao(world, patch, ao_patch, [m])
    # |x|, |z| <= 2 of half 3: inside the unfaded part (1 - FADE = 0.7 of the half-width is 2.1)
    np.testing.assert_allclose(got, _f(local[:, 0], local[:, 2]), rtol=1e-9, atol=1e-12)


def test_occlusion_fades_at_the_patch_edge_and_is_one_outside():
    patch = _patch()
    ao_patch = np.full((len(patch), 3), 0.4)
    m = np.eye(4)
    x = np.array([0.0, 3.0 * (1 - FADE / 2), 3.0, 3.5, 50.0])
    world = np.c_[x, np.zeros_like(x), np.zeros_like(x)]
    got = instanced_ground_ao(world, patch, ao_patch, [m])[:, 0]
    np.testing.assert_allclose(got, [0.4, 1 - 0.6 * 0.5, 1.0, 1.0, 1.0], atol=1e-9)


def test_overlapping_instances_multiply_their_visibilities():
    patch = _patch()
    ao_patch = np.full((len(patch), 3), 0.5)
    both = instanced_ground_ao(np.zeros((1, 3)), patch, ao_patch, [np.eye(4), _instance(1.0, 0.0, 30.0)])
    np.testing.assert_allclose(both, 0.25, atol=1e-9)
    apart = instanced_ground_ao(np.array([[0.0, 0, 0], [40.0, 0, 0]]), patch, ao_patch,
                                [np.eye(4), _instance(40.0, 0.0, 0.0)])
    np.testing.assert_allclose(apart, 0.5, atol=1e-9)


def test_a_grove_darkens_its_ground_under_the_trees_only(mitsuba_variant):
    from realtime.forward import RenderOptions, SceneRenderer
    from scenes.catalogue import grove

    sc = grove(2, tree="tree-dense-ci")
    r = SceneRenderer(sc, options=RenderOptions(supersample=1, ao_rays=16))
    try:
        ao, pos = r.ground.ao[:, 1], r.ground.mesh.positions
        trunks = np.array([m[:3, 3] for a in r.assets for m in a.instances])
        d = np.min(np.linalg.norm(pos[:, None, [0, 2]] - trunks[None, :, [0, 2]], axis=2), axis=1)
        assert ao[d < 1.0].size and ao[d < 1.0].mean() < 0.8     # under the crowns
        np.testing.assert_allclose(ao[d > 60.0], 1.0)              # far from every tree
    finally:
        r.release()
