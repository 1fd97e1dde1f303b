"""kido's Agg canvas draws text a string at a time: against matplotlib's own glyph-by-glyph rendering."""

from __future__ import annotations

import itertools
import string
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg
from matplotlib.figure import Figure
from matplotlib.font_manager import FontProperties

from kido_warp.evaluation.canvas import Canvas, StringTextRendererAgg
from kido_warp.evaluation.plots import plot_style


def _ink(canvas_type, text: str, x: float = 0.5, y: float = 0.5, **kwargs) -> np.ndarray:
    """Darkness [0, 1] of each pixel of a 3 × 1 in figure at 150 dpi (450 × 150 px) holding one text at (x, y)
    [figure fractions]."""
    canvas = canvas_type(Figure(figsize=(3, 1), dpi=150))
    canvas.figure.text(x, y, text, **kwargs)
    with plot_style():
        canvas.draw()
    return 1.0 - np.asarray(canvas.buffer_rgba())[..., :3].mean(axis=2) / 255.0


@pytest.mark.parametrize(("text", "kwargs"), [
    ("512", {"fontsize": 7, "ha": "center", "va": "center"}),
    ("Ē = 615.6 ± 0 lx   U_o ≥ 0.60 (±2σ)", {"fontsize": 8, "va": "top"}),
    ("Desk 1: pass", {"fontsize": 12, "fontweight": "bold", "va": "top", "color": "#1b7837"}),
    ("−2.0", {"fontsize": 10, "ha": "right", "va": "baseline"}),
    ("x [m] (east →)", {"fontsize": 10, "ha": "center", "va": "bottom"}),
    ("jÄ", {"fontsize": 9}),
])
def test_text_lands_where_matplotlib_draws_it(text, kwargs):
    """The same ink at the same place as matplotlib's own rendering: the total within 1 %, its centroid within
    half a pixel (kido's canvas puts a string's origin on a whole pixel) and its extent within a pixel. At each of
    8 × 8 sub-pixel positions: a string whose first glyph were misplaced by a pixel (ft2font's truncation, which
    the leading space avoids) moves its centroid by more."""
    for x, y in itertools.product((100 + np.arange(8) / 8) / 450, (50 + np.arange(8) / 8) / 150):  # [fraction]
        ours, theirs = _ink(Canvas, text, x, y, **kwargs), _ink(FigureCanvasAgg, text, x, y, **kwargs)
        assert theirs.sum() > 20  # a text was drawn
        assert ours.sum() == pytest.approx(theirs.sum(), rel=0.01)
        rows, columns = np.indices(ours.shape)
        for at in (rows, columns):
            assert (at * ours).sum() / ours.sum() == pytest.approx((at * theirs).sum() / theirs.sum(), abs=0.55)
        for axis in (0, 1):
            ours_at, theirs_at = (np.flatnonzero(a.max(axis=axis) > 0.1) for a in (ours, theirs))
            assert abs(ours_at[0] - theirs_at[0]) <= 1 and abs(ours_at[-1] - theirs_at[-1]) <= 1


def test_rotated_text_is_matplotlibs_own():
    np.testing.assert_array_equal(_ink(Canvas, "height y [m]", rotation=90, fontsize=9),
                                  _ink(FigureCanvasAgg, "height y [m]", rotation=90, fontsize=9))


@pytest.mark.parametrize("text", ["", " ", "   "])
def test_blank_text_draws_nothing(text):
    assert not _ink(Canvas, text).any()


def test_a_missing_glyph_warns_as_matplotlib_does():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        _ink(Canvas, "Büro 会议室")
    assert any("missing from font" in str(w.message) for w in caught)


def test_one_renderer_per_size():
    canvas = Canvas(Figure(figsize=(2, 1), dpi=100))
    first = canvas.get_renderer()
    assert isinstance(first, StringTextRendererAgg) and canvas.get_renderer() is first
    canvas.figure.set_size_inches(3, 1)
    assert canvas.get_renderer() is not first and canvas.get_renderer().width == 300


def test_a_cached_string_is_drawn_as_when_first_rasterised():
    """The cache tells sizes, resolutions and weights apart, and colours stay the text's own."""
    from kido_warp.evaluation import canvas

    def drawn(dpi: int) -> np.ndarray:
        figure_canvas = Canvas(Figure(figsize=(3, 1), dpi=dpi))
        for k, (size, weight, colour) in enumerate([(7, "normal", "black"), (9, "normal", "red"),
                                                    (9, "bold", "blue"), (7, "normal", "red")]):
            figure_canvas.figure.text(0.05 + 0.24 * k, 0.5, "512", fontsize=size, fontweight=weight, color=colour)
        with plot_style():
            figure_canvas.draw()
        return np.asarray(figure_canvas.buffer_rgba()).copy()

    canvas.rasterised_text.cache_clear()
    first = {dpi: drawn(dpi) for dpi in (100, 150)}
    assert canvas.rasterised_text.cache_info().misses == 6  # 3 font settings × 2 resolutions
    for dpi, pixels in first.items():
        np.testing.assert_array_equal(drawn(dpi), pixels)
        red = (pixels[..., 0] > 200) & (pixels[..., 1] < 80)
        blue = (pixels[..., 2] > 200) & (pixels[..., 0] < 80)
        q = pixels.shape[1] // 4  # a text a quarter
        assert not red[:, :q].any() and red[:, q:2 * q].any() and blue[:, 2 * q:3 * q].any() and red[:, 3 * q:].any()


_ALPHABET = string.ascii_letters + string.digits + " .,:;()[]/-+=%'°±≥≤→↑−σĒĀÄäöüß_"


@settings(max_examples=300, deadline=None)
@given(text=st.text(alphabet=_ALPHABET, min_size=1, max_size=30), size=st.sampled_from([5.0, 7.0, 8.0, 12.0]),
       bold=st.booleans())
def test_a_string_measures_as_matplotlib_measures_it(text, size, bold):
    """Layout measures with the cached rasterisation: the same width, height and descent as matplotlib's own
    measurement, to the bit (a string wholly above or below the baseline, such as "°" or "_", is measured afresh)."""
    prop = FontProperties(size=size, weight="bold" if bold else "normal")
    with plot_style():
        ours = StringTextRendererAgg(10, 10, 150).get_text_width_height_descent(text, prop, False)
        theirs = RendererAgg(10, 10, 150).get_text_width_height_descent(text, prop, False)
    assert ours == theirs
