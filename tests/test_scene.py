import numpy as np
import pytest

from scenes.catalogue import get_scene, scene_names
from scenes.errors import CanopyError
from scenes.scene import leaf_quads_mesh, load_scene, save_scene


def test_scene_toml_round_trip(tmp_path):
    scene = get_scene("leaf")
    path = save_scene(scene, tmp_path / "leaf.toml")
    back = load_scene(path)
    assert back == scene
    assert back.camera("back-lit") == scene.camera("back-lit")


@pytest.mark.parametrize("text, needle", [
    ("[scene\nname = 'x'", "malformed TOML"),
    ("[cameras.a]\nfov_y_deg = 'wide'\n[[leaves]]\n", "fov_y_deg"),
    ("[cameras.a]\nzoom = 2\n[[leaves]]\n", "unknown key"),
    ("[cameras.a]\n", "no geometry"),
    ("[cameras.a]\n[[leaves]]\nwidth = 0.0\n", "must be > 0"),
    ("[cameras.a]\n[sun]\ndirection = [0, 0, 0]\n[[leaves]]\n", "sun.direction"),
])
def test_malformed_scene_files_name_the_problem(tmp_path, text, needle):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(CanopyError) as err:
        load_scene(path)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_unknown_scene_name_lists_known_ones():
    with pytest.raises(CanopyError) as err:
        get_scene("no-such-scene")
    assert all(n in str(err.value) for n in scene_names())


def test_leaf_quad_frame_is_right_handed_with_petiole_at_bottom_middle():
    scene = get_scene("leaf")
    leaf = scene.leaves[0]
    mesh = leaf_quads_mesh([leaf])
    t, b, n = leaf.frame()
    assert np.dot(np.cross(t, b), n) == pytest.approx(1.0)
    # UV derivatives: +u along t, +v along b (no flipped UVs, thesis section 6.2.2)
    p, uv = mesh.positions.astype(np.float64), mesh.uvs.astype(np.float64)
    np.testing.assert_allclose((p[1] - p[0]) / (uv[1, 0] - uv[0, 0]) / leaf.width, t, atol=1e-6)
    np.testing.assert_allclose((p[3] - p[0]) / (uv[3, 1] - uv[0, 1]) / leaf.length, b, atol=1e-6)
    petiole = 0.5 * (p[0] + p[1])
    np.testing.assert_allclose(petiole, leaf.petiole, atol=1e-7)
