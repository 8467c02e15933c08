import numpy as np
import pytest

from scenes.errors import CanopyError
from scenes.imageio import read_exr, read_exr_channels, read_image, read_png, write_exr, write_png


def test_exr_round_trip_rgba_exact(tmp_path):
    rng = np.random.default_rng(3)
    image = (rng.random((7, 5, 4)) * 50).astype(np.float32)
    write_exr(tmp_path / "a.exr", image)
    back = read_exr(tmp_path / "a.exr")
    assert back.dtype == np.float32 and back.shape == (7, 5, 4)
    np.testing.assert_array_equal(back, image)


def test_exr_keeps_channel_names(tmp_path):
    data = np.arange(2 * 3 * 3, dtype=np.float32).reshape(2, 3, 3)
    write_exr(tmp_path / "v.exr", data, channels=("var.R", "var.G", "var.B"))
    layers = read_exr_channels(tmp_path / "v.exr")
    assert set(layers) == {"var.R", "var.G", "var.B"}
    np.testing.assert_array_equal(read_exr(tmp_path / "v.exr", channels=("var.R", "var.G", "var.B")), data)


def test_png_round_trip_within_quantisation(tmp_path):
    linear = np.linspace(0, 1, 256, dtype=np.float32)[None, :, None].repeat(3, axis=2)
    write_png(tmp_path / "g.png", linear)
    back = read_png(tmp_path / "g.png")
    # 8-bit sRGB steps are at most ~1/255 in encoded space; in linear space the step shrinks towards 0
    assert np.max(np.abs(back - linear)) < 0.01


def test_unreadable_and_missing_images_raise_one_line(tmp_path):
    bad = tmp_path / "bad.exr"
    bad.write_bytes(b"not an exr at all")
    with pytest.raises(CanopyError) as err:
        read_exr(bad)
    assert "bad.exr" in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(CanopyError, match="no such"):
        read_image(tmp_path / "missing.png")
    with pytest.raises(CanopyError, match="unsupported"):
        read_image(tmp_path / "x.tif")


def test_failed_write_leaves_no_partial_file(tmp_path):
    with pytest.raises(CanopyError):
        write_exr(tmp_path / "x.exr", np.zeros((2, 2, 5), np.float32))  # 5 channels, no names
    assert list(tmp_path.iterdir()) == []


def test_atomic_writes_get_the_usual_file_mode(tmp_path):
    """Outputs are readable like any file open() would create (mkstemp alone gives 0600)."""
    import os

    from scenes.atomic import write_text

    mask = os.umask(0)
    os.umask(mask)
    p = write_text(tmp_path / "report.html", "<p>x</p>")
    assert (p.stat().st_mode & 0o777) == (0o666 & ~mask)
