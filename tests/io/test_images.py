"""Reading the drawings' images as other tools save them (celproxy.io.images)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from celproxy.compositing.depth import figure_from_segmentation
from celproxy.errors import InputError
from celproxy.io.images import image_size, read_image


def _figure(w: int = 40, h: int = 30) -> np.ndarray:
    """(h, w) uint8: paper (255) with a dark bar off the centre, so a turn would move it."""
    a = np.full((h, w), 255, np.uint8)
    a[5:12, 3:30] = 20
    return a


def test_exif_orientation_turns_the_image_upright(tmp_path):
    """A phone or scanner stores the pixels turned and says so in EXIF (Orientation 6: turn 90° clockwise
    to view): read upright, in both the pixels and the size, as every viewer shows it."""
    upright = _figure()
    stored = np.rot90(upright, k=1)  # what a camera held sideways writes
    for ext in ("png", "jpg"):
        im = Image.fromarray(stored)
        exif = im.getexif()
        exif[0x0112] = 6
        path = tmp_path / f"turned.{ext}"
        im.save(path, exif=exif, **({"quality": 100} if ext == "jpg" else {}))
        got = read_image(path)
        assert got.shape == upright.shape and image_size(path) == (40, 30)
        assert np.abs(got.astype(int) - upright).max() < (3 if ext == "png" else 40)


def test_float_and_32_bit_images_keep_one_scale(tmp_path):
    """A float TIFF holds [0, 1] (not 0-255: it was read as near black); 32-bit integers hold 8 or 16 bits
    of data, scaled by 255 or 65535, not by each image's own maximum."""
    a = _figure().astype(np.float32) / 255.0
    Image.fromarray(a, mode="F").save(tmp_path / "f.tif")
    np.testing.assert_allclose(read_image(tmp_path / "f.tif"), a, atol=1e-6)
    Image.fromarray((_figure().astype(np.int32) * 100), mode="I").save(tmp_path / "i.tif")  # at most 25500
    assert abs(float(read_image(tmp_path / "i.tif").max()) - 25500 / 65535) < 1e-4


def test_the_drawings_size_and_a_decompression_bomb(tmp_path, monkeypatch):
    """An image of another size than the drawing's image_size, and one beyond celproxy's pixel limit,
    are refused in one line naming the file, the frame and the field."""
    import celproxy.io.images as images
    from celproxy.config import InputLimits

    Image.fromarray(_figure()).save(tmp_path / "a.png")
    with pytest.raises(InputError, match=r"is 40x30 pixels, expected 80x60") as err:
        read_image(tmp_path / "a.png", source="d.json", frame=3, field="segmentation", size=(80, 60))
    assert (err.value.frame, err.value.field) == (3, "segmentation")
    monkeypatch.setattr(images, "INPUT_LIMITS", InputLimits(max_image_pixels=400))
    with pytest.raises(InputError, match=r"40x30 pixels .*up to 0 MP"):
        read_image(tmp_path / "a.png", frame=0)


@pytest.mark.parametrize("kind", ["white on black", "black on white", "colour on white", "alpha"])
def test_a_mask_is_read_whichever_way_it_was_painted(kind):
    """solve reads a segmentation as composite does: its alpha, else what is not its black or white
    background (before, "first channel > 0": a colour-on-white mask was all figure)."""
    fig = np.zeros((30, 40), bool)
    fig[8:22, 10:30] = True
    if kind == "white on black":
        m = np.where(fig, 255, 0).astype(np.uint8)
    elif kind == "black on white":
        m = np.where(fig, 0, 255).astype(np.uint8)
    elif kind == "colour on white":
        m = np.full((30, 40, 3), 255, np.uint8)
        m[fig] = (40, 200, 60)
    else:
        m = np.zeros((30, 40, 4), np.uint8)
        m[..., :3] = 255  # the figure's colour is white too: only the alpha tells
        m[..., 3] = np.where(fig, 255, 0)
    assert np.array_equal(figure_from_segmentation(m), fig)
