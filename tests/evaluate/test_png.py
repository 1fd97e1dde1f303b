"""PNG files and row streams (kido_warp.evaluation.png) against PIL's decoder and zlib's."""

from __future__ import annotations

import io
import zlib

import numpy as np
import pytest
from PIL import Image

from kido_warp.evaluation.png import RowStream, encode_png


@pytest.fixture
def rgb() -> np.ndarray:
    """A flat band, a gradient and noise (every filter-free byte value), 37 × 23 (odd sizes)."""
    image = np.random.default_rng(3).integers(0, 256, (37, 23, 3), dtype=np.uint8)
    image[:10] = (250, 250, 250)
    image[10:20] = np.linspace(0, 255, 23).astype(np.uint8)[None, :, None]
    return image


def test_a_png_decodes_to_its_pixels_and_states_its_resolution(rgb) -> None:
    png, rows = encode_png(np.dstack([rgb, np.full(rgb.shape[:2], 255, np.uint8)])[..., :3], 150)  # strided input
    assert rows is None
    with Image.open(io.BytesIO(png)) as image:
        image.load()  # checks every chunk's CRC and the stream's checksum
        assert image.mode == "RGB" and image.info["dpi"] == pytest.approx((150, 150), abs=0.02)
        np.testing.assert_array_equal(np.asarray(image), rgb)


@pytest.mark.parametrize("split", [0, 1, 14, 36, 37])
def test_the_rows_below_a_split_are_the_pngs_own_bytes_and_a_stream_of_their_own(rgb, split: int) -> None:
    png, rows = encode_png(rgb, 100, split=split)
    assert (rows.width, rows.height) == (23, 37 - split)
    np.testing.assert_array_equal(rows.rgb(), rgb[split:])  # zlib checks the header and the checksum
    assert zlib.decompress(rows.data)[::1 + 3 * 23] == bytes(37 - split)  # every row's filter byte: 0 (none)
    assert rows.data[2:-4] in png  # the very bytes of the file (what the report prints), header and checksum aside
    with Image.open(io.BytesIO(png)) as image:
        np.testing.assert_array_equal(np.asarray(image), rgb)  # the split leaves the file as it was


def test_a_row_stream_of_an_image(rgb) -> None:
    rows = RowStream.of(rgb[5:])
    assert (rows.width, rows.height) == (23, 32)
    np.testing.assert_array_equal(rows.rgb(), rgb[5:])
