"""The Agg canvas of kido's PNGs: matplotlib's own, with each text rasterised as one string.

Matplotlib 3.11 draws a text glyph by glyph from Python (a FreeType transform, a render and a blit per glyph, about
35 µs each), and that loop was half the CPU time of the office's output step (tests/benchmarks/bench_outputs.py,
docs/outputs.md "Speed"). FreeType's whole-string rasteriser behind ``FT2Font.set_text`` and
``draw_glyphs_to_bitmap`` (matplotlib's text path up to 3.10, still public in 3.11) lays out and draws a string in
one call, and a string drawn before at the same font, size and resolution is taken from a cache. The text lands
where matplotlib's layout put it (that layout measures with ``set_text`` too), its origin on a whole pixel
(matplotlib's own path keeps the fraction: the two differ by at most half a pixel each way), with the same ink.
Rotated text and mathtext keep matplotlib's own path.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg, get_hinting_flag
from matplotlib.font_manager import FontProperties
from matplotlib.ft2font import FT2Font, Kerning
from numpy.typing import NDArray

TEXT_CACHE_SIZE = 1024
"""Most rasterised strings kept. A plan draws about 60 texts, and the office's 21 plans and overview 450 different
ones (tick labels, colour-bar and uniformity ticks and many values recur from plan to plan). A long title line takes
about 15 kB, so the cache stays within a few MB also in ``kido view``, whose panel's numbers change as it
converges."""


@dataclass(frozen=True)
class RasterisedText:
    """A string as FreeType rasterised it, led by a space (:func:`rasterised_text`).

    Attributes:
        image: The bitmap [rows, columns] (coverage 0–255).
        x_min: Left edge of the string's bbox [26.6 fixed point px] right of the space's origin.
        y_max, y_min: Top and bottom of the bbox [26.6 px] above the baseline (the space's empty bbox holds the
            baseline's point: y_min ≤ 0 ≤ y_max).
        width: The string's advance [px], as matplotlib measures it.
        origin: How far the string's origin lies right of the space's [px].
    """

    image: NDArray[np.uint8]
    x_min: int
    y_max: int
    y_min: int
    width: float
    origin: float


@functools.lru_cache(maxsize=TEXT_CACHE_SIZE)
def rasterised_text(s: str, font: FT2Font, size: float, dpi: float, antialiased: bool, flags: int) -> RasterisedText:
    """``s`` rasterised by ``font`` (set to ``size`` [pt] at ``dpi``), led by a space.

    Led by a space, the string's bbox starts at its origin, a whole pixel, and FreeType places every glyph exactly;
    with a fractional start, ft2font truncates the first glyph's place and floors the others' (the first digit of
    a number would sit a pixel too close to the second)."""
    space, first = font.get_char_index(ord(" ")), font.get_char_index(ord(s[0])) if s else 0
    origin = (font.load_glyph(space, flags=flags).horiAdvance + font.get_kerning(space, first, Kerning.DEFAULT)) / 64
    font.set_text(" " + s, 0.0, flags=flags)
    font.draw_glyphs_to_bitmap(antialiased=antialiased)
    image = np.array(font.get_image())  # a copy: the font reuses its buffer
    advance, height = font.get_width_height()
    y_min = -font.get_descent()
    return RasterisedText(image, font.get_bitmap_offset()[0], height + y_min, y_min, advance / 64 - origin, origin)


class StringTextRendererAgg(RendererAgg):
    """Matplotlib's Agg renderer with horizontal plain text measured and drawn a string at a time, once (module
    docstring)."""

    def _rasterised(self, s: str, prop: FontProperties, antialiased: bool = True) -> RasterisedText:
        font = self._prepare_font(prop)  # at the text's size and this resolution
        return rasterised_text(s, font, prop.get_size_in_points(), self.dpi, antialiased, get_hinting_flag())

    def get_text_width_height_descent(self, s, prop, ismath):  # noqa: D102 (RendererBase's)
        if not ismath:
            text = self._rasterised(s, prop)
            if text.y_min < 0 < text.y_max:  # the string's own bbox holds the baseline: the space's point added nothing
                return text.width, (text.y_max - text.y_min) / 64, -text.y_min / 64
        return super().get_text_width_height_descent(s, prop, ismath)

    def draw_text(self, gc, x, y, s, prop, angle, ismath=False, mtext=None):  # noqa: D102 (RendererBase's)
        if ismath or angle:
            super().draw_text(gc, x, y, s, prop, angle, ismath=ismath, mtext=mtext)
            return
        text = self._rasterised(s, prop, gc.get_antialiased())
        # Bitmap row r lies ⌊y_max⌋ + 1 − r pixels above the baseline (ft2font.cpp's draw_glyphs_to_bitmap),
        # column c lies c + ⌊x_min⌋ pixels right of the space's origin.
        left = round(x - text.origin) + text.x_min // 64
        top = round(y) - text.y_max // 64 - 1  # y grows downward here
        self._renderer.draw_text_image(text.image, left, top + text.image.shape[0], 0.0, gc)  # its bottom edge


class Canvas(FigureCanvasAgg):
    """A :class:`~matplotlib.backends.backend_agg.FigureCanvasAgg` that draws with :class:`StringTextRendererAgg`
    (one renderer per size and resolution, reused like Agg's own)."""

    _renderer_key: tuple[int, int, float] | None = None

    def get_renderer(self) -> RendererAgg:  # noqa: D102 (FigureCanvasAgg's)
        width, height = self.get_width_height(physical=True)
        key = (width, height, self.figure.dpi)
        if key != self._renderer_key:
            self.renderer = StringTextRendererAgg(width, height, self.figure.dpi)
            self._renderer_key = key
        return self.renderer
