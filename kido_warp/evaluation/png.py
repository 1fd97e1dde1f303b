"""PNG files written with zlib directly: the rows unfiltered (PNG filter type 0) in one IDAT chunk, and, where
asked, the rows from one row down also as a zlib stream of their own (the report's picture of a plan, printed from
those very bytes: a PDF image with FlateDecode and PNG predictors takes a PNG's IDAT data as it is).

Why not PIL: its encoder tries PNG's five filters on every row and keeps the best, which took 70 % of its time
on the plans (flat false colours on white compress as well unfiltered): the office's 21 plans take 0.16 s here
against 0.42 s with PIL at the same zlib level, for 2 % smaller files (tests/benchmarks/bench_outputs.py).
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

LEVEL = 3
"""zlib level: files 6 % larger than PIL's default (level 6 and its filter search), written in 30 % of its time."""
_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@dataclass(frozen=True)
class RowStream:
    """An RGB image of ``width`` × ``height`` pixels as a zlib stream (``data``) of its rows, top row first, each
    led by PNG's filter byte 0: what a PNG's IDAT chunks hold, and what a PDF image with ``/FlateDecode`` and
    ``/DecodeParms << /Predictor 15 /Colors 3 /Columns width >>`` takes."""

    width: int
    height: int
    data: bytes

    @classmethod
    def of(cls, rgb: NDArray[np.uint8]) -> RowStream:
        """The stream of an RGB image [H, W, 3]."""
        height, width = rgb.shape[:2]
        return cls(width, height, _compress(_rows(rgb), 0)[0])

    def rgb(self) -> NDArray[np.uint8]:
        """The image as RGB [H, W, 3]."""
        rows = np.frombuffer(zlib.decompress(self.data), np.uint8).reshape(self.height, 1 + 3 * self.width)
        return rows[:, 1:].reshape(self.height, self.width, 3).copy()


def encode_png(rgb: NDArray[np.uint8], dpi: float, *, split: int | None = None) -> tuple[bytes, RowStream | None]:
    """An RGB image [H, W, 3] as a PNG file that states its resolution ``dpi`` [dots per inch], and with ``split``
    the rows ``split`` … H - 1 as a :class:`RowStream` of their own: the file's own compressed bytes from there on
    (the compressor flushed to a byte boundary at that row, so what follows depends on nothing before it), with a
    zlib header and checksum of their own."""
    height, width = rgb.shape[:2]
    rows = _rows(rgb)
    stream, tail = _compress(rows, split or 0)
    ppm = round(dpi / 0.0254)  # pixels per metre, as PIL writes (and reads back) a resolution
    png = b"".join((_SIGNATURE, _chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)),
                    _chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1)), _chunk(b"IDAT", stream), _chunk(b"IEND", b"")))
    return png, RowStream(width, height - split, tail) if split is not None else None


def _rows(rgb: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """The rows of ``rgb`` [H, W, 3] each led by filter byte 0 [H, 1 + 3W] (one copy, from any strides)."""
    height, width = rgb.shape[:2]
    rows = np.zeros((height, 1 + 3 * width), np.uint8)
    rows[:, 1:].reshape(height, width, 3)[...] = rgb
    return rows


def _compress(rows: NDArray[np.uint8], split: int) -> tuple[bytes, bytes]:
    """The zlib stream of ``rows``, and that of rows ``split`` onwards alone (the same stream for split 0): a full
    flush before row ``split`` makes the compressed bytes after it a deflate stream of their own."""
    data = memoryview(rows).cast("B")
    cut = split * rows.shape[1]
    compressor = zlib.compressobj(LEVEL)
    head = compressor.compress(data[:cut]) + compressor.flush(zlib.Z_FULL_FLUSH) if cut else b""
    rest = compressor.compress(data[cut:]) + compressor.flush()
    if not cut:
        return rest, rest
    header = head[:2]  # the stream's zlib header; the whole stream's checksum ends `rest`
    return head + rest, header + rest[:-4] + struct.pack(">I", zlib.adler32(data[cut:]))


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(data, zlib.crc32(kind)))
