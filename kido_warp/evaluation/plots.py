"""False-colour plans of measuring surfaces in room coordinates (PNG, and the report's pages) and the overview sheet.

Figures are plain ``matplotlib.figure.Figure`` objects (no pyplot state, no GUI backend) with fixed layouts (no
layout engine: every box is placed in inches). :func:`draw_surface_plan` draws one surface's plan into any figure
or part of one, so the PNG (:func:`surface_figure`) and the PDF report draw the same picture. How a surface lies on
its plan (room coordinates, luminaire symbols) is :mod:`.plan`'s.

A plan shows the simulated values as false colours (masked grid cells, those a partial surface does not have,
hatched), the luminaires in front of the surface, isolux lines, the values at the EN 12464-1 grid points
(:func:`value_grid`) where they are legible, and a title block with the verdict, the statistics with their error
bars (±2σ) and every check. Isolux lines are drawn on a coarse grid (:data:`ISOLUX_GRID` cells a side, block
means) smoothed by a Gaussian just wide enough that the smoothed Monte Carlo noise is a small fraction of the line
spacing (:data:`ISOLUX_NOISE_FRACTION`); converged or exact results are not smoothed.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection, QuadMesh
from matplotlib.figure import Figure
from matplotlib.image import BboxImage
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle
from matplotlib.ticker import MaxNLocator
from matplotlib.transforms import Bbox, TransformedBbox
from numpy.typing import NDArray

from kido_warp.evaluation.canvas import Canvas
from kido_warp.evaluation.checks import uniformity_check
from kido_warp.evaluation.colormaps import ColorMapping, surface_mapping, uniformity_color
from kido_warp.evaluation.evaluation import Evaluation, SurfaceEvaluation
from kido_warp.evaluation.glare import Glare
from kido_warp.evaluation.labels import surface_label, surface_labels
from kido_warp.evaluation.plan import PlanGeometry, draw_luminaires, plan_geometry
from kido_warp.evaluation.png import RowStream, encode_png
from kido_warp.evaluation.summary import (
    INFORMATIVE_COLUMNS,
    INFORMATIVE_WORDS,
    SUMMARY_COLUMNS,
    error_text,
    room_text,
    room_verdict,
    summary_rows,
)
from kido_warp.evaluation.verdict import COVERAGE_K, Check
from kido_warp.scene.model import Scene
from kido_warp.scene.surfaces import grid_resolution

ISOLUX_LEVELS = 8
"""Approximate number of isolux lines per surface (rounded to nice illuminance values)."""
ISOLUX_GRID = 32
"""Isolux lines are traced on at most this many cells a side (block means of the simulated grid)."""
ISOLUX_NOISE_FRACTION = 0.05
"""Smoothed noise allowed for isolux lines, as a fraction of their spacing."""
MAX_SMOOTHING_FRACTION = 0.1
"""Widest smoothing for isolux lines [standard deviation, as a fraction of the grid's smaller side]."""
VERDICT_COLORS = {"pass": "#1b7837", "fail": "#b2182b", "uncertain": "#e08214", None: "#555555"}
CHECK_WORDS = {"pass": "met", "fail": "not met", "uncertain": "uncertain", None: "unknown"}
DPI = 150
"""Resolution of the PNGs [dots per inch], which are also the report's pictures of the plans (printed 1:1)."""
OVERVIEW_DPI = 100
"""Resolution of the overview sheet (a screen's page, not printed) [dots per inch]."""
VALUE_FONT_PT = 7.0
"""Size of the values printed at the grid points [pt]; smaller grids get none rather than smaller digits."""
MIN_VALUE_FONT_PT = 5.0
VALUE_GID = "kido-value"
"""``gid`` of the value texts (to tell them from the isolux labels)."""
TITLE_GID = "kido-title"
"""``gid`` of the title block's lines."""
DARK_BACKGROUND = 0.45
"""Values on a cell colour darker than this relative luminance are printed white, else black."""
STYLE = {"text.hinting": "no_hinting", "font.enable_last_resort": False}
"""rcParams under which kido measures and draws its figures (:func:`plot_style`). Glyphs are not hinted:
FreeType's autohinting was a sixth of a plan's drawing time (tests/benchmarks/bench_outputs.py), and at 150 dpi
unhinted text reads as well. No Last Resort font behind DejaVu Sans (6 % of the text's time): a character DejaVu
lacks is drawn as an empty box instead of its Unicode block's sign, with the same "Glyph … missing" warning."""

# Fixed layout of a surface plan [inches].
PNG_WIDTH_IN = 7.5
LEFT_IN, RIGHT_IN = 0.85, 1.15  # y tick labels and label; colour bar and its labels
BAR_GAP_IN, BAR_WIDTH_IN = 0.15, 0.18
TITLE_IN = 1.1
TITLE_INSET = 0.3
"""The title block starts this fraction of LEFT_IN from the page's left edge."""
TITLE_LINE_IN = 0.155
"""Spacing of the title block's lines after the first [in]."""
BOTTOM_IN = 0.55
UNROLLED_BOTTOM_IN = 0.75  # the azimuth ticks take two lines (degrees and compass direction)
UNIFORMITY_IN = 0.7  # the uniformity bar and its label below the plan
PLAN_HEIGHT_IN = (1.4, 5.5)  # the smallest and largest plan height of a PNG


@contextmanager
def plot_style() -> Iterator[None]:
    """Measure and draw kido's figures under :data:`STYLE` (text is measured as it is drawn: both within)."""
    with matplotlib.rc_context(STYLE):
        yield


@dataclass(frozen=True)
class SurfacePlan:
    """What :func:`draw_surface_plan` made: the plan's axes, the cells' mesh, the geometry and the colour mapping
    (its colour bar's ticks run from 0 to ``mapping.ticks[-1]``)."""

    ax: Axes
    mesh: QuadMesh
    geometry: PlanGeometry
    mapping: ColorMapping


def surface_mapping_of(s: SurfaceEvaluation) -> ColorMapping:
    """The colour mapping of a surface's plan (covers its own range: :func:`.colormaps.surface_mapping`)."""
    return surface_mapping(s.surface.type, s.requirement, s.metrics.E_max)


def draw_plan(ax: Axes, s: SurfaceEvaluation, scene: Scene | None = None, *, mapping: ColorMapping | None = None,
              isolux: bool = True, values: bool = True, luminaire_labels: bool = True, ticks: int = 7,
              tick_fontsize: float | None = None) -> QuadMesh:
    """Draw a surface's false-colour plan into ``ax`` in room coordinates (:mod:`.plan`): the cells, the luminaires
    of ``scene`` in front of it, and optionally isolux lines and the EN 12464-1 value grid; about ``ticks`` ticks
    per axis, labelled at ``tick_fontsize`` [pt] (None: rcParams').

    Returns:
        The cells' mesh (for a colour bar).
    """
    geometry = plan_geometry(s.surface)
    mapping = mapping or surface_mapping_of(s)
    nu, nv = s.surface.resolution
    grid = s.surface.on_grid(s.E_lux)
    X, Y = geometry.corners(nu, nv)
    mesh = ax.pcolormesh(X, Y, grid, cmap=mapping.cmap, norm=mapping.norm, shading="flat", antialiased=False,
                         rasterized=True)
    geometry.set_axes(ax, ticks=ticks, fontsize=tick_fontsize)
    if s.surface.cells is not None:  # cells the surface does not have: hatched
        ax.patch.set_facecolor("#f0f0f0")
        ax.patch.set_hatch("////")
        ax.patch.set_edgecolor("#b0b0b0")
    if isolux:
        _draw_isolux(ax, s, geometry)
    if values:
        _draw_values(ax, s, geometry, mapping)
    if scene is not None:
        draw_luminaires(ax, scene, geometry.to_plane, labels=luminaire_labels, aiming=geometry.kind == "plan")
    return mesh


def _draw_isolux(ax: Axes, s: SurfaceEvaluation, geometry: PlanGeometry) -> None:
    nu, nv = s.surface.resolution
    cu, cv = min(nu, ISOLUX_GRID), min(nv, ISOLUX_GRID)
    if min(cu, cv) < 2:
        return
    coarse, count = _block_means(s.surface.on_grid(s.E_lux), cu, cv)
    lo, hi = float(coarse.min()), float(coarse.max())
    levels = [v for v in MaxNLocator(ISOLUX_LEVELS).tick_values(lo, hi) if lo < v < hi] if hi > lo else []
    if not levels:
        return
    spacing = levels[1] - levels[0] if len(levels) > 1 else hi - lo
    noise = float(np.sqrt(np.mean(s.stderr_lux**2)) / math.sqrt(max(count, 1.0)))
    filled = coarse.filled(float(coarse.mean()))
    smooth = np.ma.masked_array(_smoothed(filled, noise, spacing, wrap=geometry.kind == "unrolled"),
                                mask=np.ma.getmaskarray(coarse))
    x, y = geometry.centres(cu, cv)
    lines = ax.contour(x, y, smooth, levels=levels, colors="black", linewidths=0.6)
    ax.clabel(lines, fmt="%g", fontsize=7)


def _block_means(grid: np.ma.MaskedArray, cu: int, cv: int) -> tuple[np.ma.MaskedArray, float]:
    """Means of ``grid`` [nu, nv] over cu × cv blocks (masked cells left out; a block of only masked cells is
    masked), and the mean number of cells per block."""
    nu, nv = grid.shape
    starts_u, starts_v = (np.linspace(0, n, c + 1).astype(int)[:-1] for n, c in ((nu, cu), (nv, cv)))
    valid = ~np.ma.getmaskarray(grid)
    sums = np.add.reduceat(np.add.reduceat(np.where(valid, grid.filled(0.0), 0.0), starts_u, 0), starts_v, 1)
    counts = np.add.reduceat(np.add.reduceat(valid.astype(float), starts_u, 0), starts_v, 1)
    means = np.ma.masked_array(sums / np.maximum(counts, 1), mask=counts == 0)
    return means, float(valid.sum() / max((counts > 0).sum(), 1))


def _smoothed(grid: NDArray[np.float64], noise: float, spacing: float, *, wrap: bool) -> NDArray[np.float64]:
    """``grid`` convolved with a Gaussian of s cells, where the noise left, about noise / (2√π·s) for
    independent points, is ``ISOLUX_NOISE_FRACTION`` of ``spacing``; columns wrap around for cylinders."""
    s = noise / (2 * math.sqrt(math.pi) * ISOLUX_NOISE_FRACTION * spacing)
    s = min(s, MAX_SMOOTHING_FRACTION * min(grid.shape))
    if s < 0.5:  # narrower than half a cell: smoothing would not change the lines
        return grid
    offsets = np.arange(-math.ceil(3 * s), math.ceil(3 * s) + 1)
    kernel = np.exp(-0.5 * (offsets / s) ** 2)
    kernel /= kernel.sum()
    r = len(offsets) // 2
    padded = np.pad(grid, ((r, r), (0, 0)), mode="edge")
    padded = np.pad(padded, ((0, 0), (r, r)), mode="wrap" if wrap else "edge")
    rows = np.apply_along_axis(np.convolve, 0, padded, kernel, mode="valid")
    return np.apply_along_axis(np.convolve, 1, rows, kernel, mode="valid")


def value_grid(s: SurfaceEvaluation) -> tuple[NDArray[np.float64], NDArray[np.float64], np.ma.MaskedArray]:
    """The values a planner reads off the plan: at the EN 12464-1 grid points of the surface (its grid rule,
    :func:`kido_warp.scene.surfaces.grid_resolution`), each the simulated value of the cell that holds the point;
    a surface simulated on a grid no finer than that gives its own cells.

    Returns:
        Grid parameters s, t ∈ (0, 1) of the points (each shape [a, b]) and their values [lx] (masked where the
        surface has no cell).
    """
    nu, nv = s.surface.resolution
    geometry = plan_geometry(s.surface)
    width, height = (float(np.hypot(*d)) for d in (geometry.du, geometry.dv))
    if geometry.kind == "unrolled":
        width = 2 * math.pi * float(s.surface.frame["radius"])
    a, b = grid_resolution(width, height)
    a, b = min(a, nu), min(b, nv)
    ps, pt = np.meshgrid((np.arange(a) + 0.5) / a, (np.arange(b) + 0.5) / b, indexing="ij")
    grid = s.surface.on_grid(s.E_lux)
    return ps, pt, grid[(ps * nu).astype(int), (pt * nv).astype(int)]


def _draw_values(ax: Axes, s: SurfaceEvaluation, geometry: PlanGeometry, mapping: ColorMapping) -> None:
    ps, pt, values = value_grid(s)
    a, b = ps.shape
    digits = max(len(f"{v:.0f}") for v in values.compressed()) if values.count() else 0
    if not digits:
        return
    box = ax.get_position()  # as placed (the equal aspect is the box's own): its data scale as drawn
    figure_w, figure_h = ax.figure.get_size_inches()
    (x0, x1), (y0, y1) = geometry.limits
    scale_x = box.width * figure_w * 72 / max(x1 - x0, 1e-9)  # [pt per plan unit]
    scale_y = box.height * figure_h * 72 / max(y1 - y0, 1e-9)
    if geometry.equal_aspect:
        scale_x = scale_y = min(scale_x, scale_y)
    cell_w = (abs(geometry.du[0]) / a + abs(geometry.dv[0]) / b) * scale_x  # a value cell on paper [pt]
    cell_h = (abs(geometry.du[1]) / a + abs(geometry.dv[1]) / b) * scale_y
    size = min(VALUE_FONT_PT, cell_w / (0.62 * digits + 0.4), cell_h / 1.3)
    if size < MIN_VALUE_FONT_PT:
        return
    x, y = geometry.at(ps, pt)
    colours = mapping.to_rgba(values.filled(0.0))
    luminance = colours[..., :3] @ np.array([0.2126, 0.7152, 0.0722])
    for k in zip(*np.nonzero(~np.ma.getmaskarray(values)), strict=True):
        ax.text(x[k], y[k], f"{values[k]:.0f}", fontsize=size, ha="center", va="center", zorder=4, gid=VALUE_GID,
                color="white" if luminance[k] < DARK_BACKGROUND else "black")


def title_lines(s: SurfaceEvaluation, label: str | None = None) -> tuple[str, ...]:
    """The title block of a surface's plan: its name and verdict, what it is and its task, the statistics with
    their error bars (±2σ), the required checks with their outcomes and, where the task has any, the informative
    ones (:func:`checks_text`)."""
    m, r = s.metrics, s.requirement
    name = label or surface_label(s.surface)
    kind = {"plan": "plan (top view)", "elevation": "elevation (seen from the room)",
            "unrolled": "unrolled cylinder"}[plan_geometry(s.surface).kind]
    task = f"task {r.ref}: {r.name}" if r else "no requirement"
    k = COVERAGE_K

    def pm(value: float, stderr: float, digits: int = 1) -> str:
        return f"{value:.{digits}f} ± {error_text(k * stderr)}"

    statistics = (f"Ē = {pm(m.E_avg, m.stderr_avg)} lx   E_min = {pm(m.E_min, m.stderr_min)} lx   "
                  f"E_max = {pm(m.E_max, m.stderr_max)} lx   U_o = {pm(m.U_o, m.stderr_U_o, 2)}   (±{k:g}σ)")
    return (f"{name}: {s.verdict or 'no requirement'}", f"{s.surface.type.capitalize()}, {kind}; {task}",
            statistics, *checks_text(s.checks))


def checks_text(checks: Sequence[Check]) -> tuple[str, ...]:
    """The checks with their outcomes: one line of the required ones ("Required: Ē_m,r ≥ 500 lx: met; U_o ≥ 0.60:
    not met"), and one of the informative ones where there are any ("Informative: Ē_m,m ≥ 1000 lx: not reached
    (…)"): EN 12464-1's modified maintained illuminance applies only where the task's context raises the
    requirement, so falling short of it is no failure."""
    def one(c: Check, words: dict) -> str:
        limit = "no limit given" if c.limit is None else f"{c.rule.relation} {c.rule.limit_text(c.limit)}"
        return f"{c.rule.label} {limit}: {words[c.verdict]}"

    required = [one(c, CHECK_WORDS) for c in checks if c.required]
    informative = [one(c, INFORMATIVE_WORDS) for c in checks if not c.required]
    lines = ["Required: " + ("; ".join(required) if required else "nothing")]
    if informative:
        lines.append("Informative: " + "; ".join(informative) + " (modified value, for demanding contexts only; "
                     "not in the verdict)")
    return tuple(lines)


def _plan_box(s: SurfaceEvaluation, geometry: PlanGeometry, width: float, height: float) -> tuple[float, float]:
    """Size [in] of the plan within ``width`` × ``height`` [in]: true to scale where one metre is as long both
    ways, else (an unrolled cylinder) as wide as there is room and as high as its unrolled shape, within
    :data:`PLAN_HEIGHT_IN`."""
    if geometry.equal_aspect:
        w_m, h_m = geometry.size
        scale = min(width / w_m, height / h_m)
        return w_m * scale, h_m * scale
    circumference = 2 * math.pi * float(s.surface.frame["radius"])
    return width, min(height, max(min(PLAN_HEIGHT_IN[0], height), width * geometry.size[1] / circumference))


def surface_figure_size(s: SurfaceEvaluation) -> tuple[float, float]:
    """Size [in] of a surface's PNG: :data:`PNG_WIDTH_IN` wide, the plan true to scale within
    :data:`PLAN_HEIGHT_IN`, plus the title block, axis labels and uniformity bar."""
    geometry = plan_geometry(s.surface)
    width, height = geometry.size
    if geometry.kind == "unrolled":
        height, width = height, 2 * math.pi * float(s.surface.frame["radius"])
    plan_width = PNG_WIDTH_IN - LEFT_IN - RIGHT_IN
    plan_height = min(max(plan_width * height / width, PLAN_HEIGHT_IN[0]), PLAN_HEIGHT_IN[1])
    return PNG_WIDTH_IN, TITLE_IN + plan_height + _bottom_in(s, geometry)


def _bottom_in(s: SurfaceEvaluation, geometry: PlanGeometry) -> float:
    bottom = UNROLLED_BOTTOM_IN if geometry.kind == "unrolled" else BOTTOM_IN
    return bottom + (UNIFORMITY_IN if uniformity_check(s.checks) is not None else 0.0)


def draw_surface_plan(figure: Figure, s: SurfaceEvaluation, scene: Scene | None = None, *, label: str | None = None,
                      rect: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0)) -> SurfacePlan:
    """Draw one surface's plan page into ``rect`` (left, bottom, width, height as fractions of ``figure``): the
    title block (:func:`draw_title_block`), the false-colour plan in room coordinates (:func:`draw_plan`) with its
    colour bar, and for surfaces with a uniformity limit the uniformity bar. The layout is fixed in inches, so
    the same call serves a PNG and the panel of ``kido view``.

    Args:
        figure: The figure to draw into.
        s: The evaluated surface.
        scene: Its scene, for the luminaire symbols (None: none drawn).
        label: The surface's name in the title (None: :func:`kido_warp.evaluation.labels.surface_label`).
        rect: The part of ``figure`` to fill.
    """
    fw, fh = figure.get_size_inches()
    left, bottom, width, height = rect[0] * fw, rect[1] * fh, rect[2] * fw, rect[3] * fh  # inches
    geometry = plan_geometry(s.surface)
    uniformity = uniformity_check(s.checks)
    lower = _bottom_in(s, geometry)
    available_w = max(width - LEFT_IN - RIGHT_IN, 0.5)
    available_h = max(height - TITLE_IN - lower, 0.5)
    plan_w, plan_h = _plan_box(s, geometry, available_w, available_h)
    x0, top = left + LEFT_IN, bottom + height - TITLE_IN
    y0 = top - plan_h

    def box(x: float, y: float, w: float, h: float) -> tuple[float, float, float, float]:
        return x / fw, y / fh, w / fw, h / fh

    ax = figure.add_axes(box(x0, y0, plan_w, plan_h))
    mapping = surface_mapping_of(s)
    mesh = draw_plan(ax, s, scene, mapping=mapping)
    draw_colour_bar(figure, mapping, box(x0 + plan_w + BAR_GAP_IN, y0, BAR_WIDTH_IN, plan_h))
    draw_title_block(figure, s, label, left + LEFT_IN * TITLE_INSET, bottom + height)
    if uniformity is not None:
        _draw_uniformity_bar(figure, uniformity, box(x0, y0 - lower + 0.33, plan_w, 0.16))
    return SurfacePlan(ax, mesh, geometry, mapping)


def draw_title_block(figure: Figure, s: SurfaceEvaluation, label: str | None, left: float, top: float) -> None:
    """The title block of a surface's plan (:func:`title_lines`) with its left edge at ``left`` and its top at
    ``top`` [in from the figure's lower left corner]; it takes :data:`TITLE_IN` of height."""
    fw, fh = figure.get_size_inches()
    first, *others = title_lines(s, label)
    figure.text(left / fw, (top - 0.1) / fh, first, fontsize=12, va="top", fontweight="bold",
                color=VERDICT_COLORS[s.verdict], gid=TITLE_GID)
    for n, line in enumerate(others):
        figure.text(left / fw, (top - 0.4 - TITLE_LINE_IN * n) / fh, line, fontsize=8, va="top", gid=TITLE_GID)


def picture_top_in(s: SurfaceEvaluation) -> float:
    """How far below the top of a surface's plan page its title block ends [in]: the report's picture of the page
    starts there (with what reaches above the plan: its top tick label, luminaire names on its edge)."""
    return 0.4 + TITLE_LINE_IN * (len(title_lines(s)) - 2) + 0.14  # the last line's top, and 8 pt of text


@dataclass(frozen=True)
class PlanPicture:
    """A surface's plan page drawn once (:func:`render_surface`), for its PNG and the report's page.

    Attributes:
        png: The PNG file (the whole page, title block included); empty where not asked for.
        picture: The page below its title block (:func:`picture_top_in`: the plan, its colour bar and the
            uniformity bar) as compressed rows, for the report, which writes the title block as text of its own
            and prints these bytes as they are (with a PNG, its own bytes from that row on: :mod:`.png`); None
            where not asked for.
        dpi: The resolution of both [dots per inch].
    """

    png: bytes
    picture: RowStream | None
    dpi: float

    @property
    def picture_in(self) -> tuple[float, float]:
        """Width and height of :attr:`picture` [in] (0 × 0 without one)."""
        w, h = (self.picture.width, self.picture.height) if self.picture is not None else (0, 0)
        return w / self.dpi, h / self.dpi


def surface_pixels(s: SurfaceEvaluation, scene: Scene | None = None, *, label: str | None = None,
                   dpi: float = DPI) -> NDArray[np.uint8]:
    """A surface's plan page (:func:`draw_surface_plan`, sized by :func:`surface_figure_size`) rasterised at
    ``dpi``: RGBA [H, W, 4], opaque."""
    canvas = Canvas(Figure(figsize=surface_figure_size(s), dpi=dpi))  # before drawing: text is measured
    with plot_style():
        draw_surface_plan(canvas.figure, s, scene, label=label)  # with its renderer, not a new one each (clabel)
        canvas.draw()
    return np.asarray(canvas.buffer_rgba())


def render_surface(s: SurfaceEvaluation, scene: Scene | None = None, *, label: str | None = None,
                   picture: bool = True, png: bool = True, dpi: float = DPI) -> PlanPicture:
    """Draw a surface's plan page (:func:`surface_pixels`) once: with ``png`` its PNG (else empty: a report of its
    own), with ``picture`` the part below the title block for the report."""
    rgb = surface_pixels(s, scene, label=label, dpi=dpi)[..., :3]
    top = round(picture_top_in(s) * dpi)
    if png:
        data, below = encode_png(rgb, dpi, split=top if picture else None)
    else:
        data, below = b"", RowStream.of(rgb[top:]) if picture else None
    return PlanPicture(data, below, dpi)


def draw_colour_bar(figure: Figure, mapping: ColorMapping, rect: tuple[float, float, float, float], *,
                    fontsize: float = 8.0, label: bool = True) -> None:
    """A vertical colour bar of ``mapping`` in ``rect`` (figure fractions): one band per entry of its colour
    table, placed by its norm (so the workspace map's hard breaks and a raised top show as they map), ticked at
    ``mapping.ticks``. Drawn as figure artists, not an Axes (no tick machinery: a fraction of the time); the bands
    are one image of the colour table (one pixel row per entry, drawn unresampled), not a polygon each: in a PDF
    hundreds of polygons cost more than the rest of a plan."""
    left, bottom, width, height = rect
    n = mapping.cmap.N
    box = TransformedBbox(Bbox.from_bounds(left, bottom, width, height), figure.transFigure)
    bands = BboxImage(box, interpolation="none", origin="lower")
    bands.set_data(mapping.cmap(np.arange(n))[:, None, :])  # entry k at rows k (bottom) … : norm position k / n
    figure.add_artist(bands)
    figure.add_artist(Rectangle((left, bottom), width, height, transform=figure.transFigure, fill=False,
                                linewidth=0.8))
    tick_w = 0.25 * width
    for tick in mapping.ticks:
        y = bottom + height * float(np.clip(mapping.norm(tick), 0.0, 1.0))
        figure.add_artist(Line2D([left + width, left + width + tick_w], [y, y], transform=figure.transFigure,
                                 color="black", linewidth=0.8))
        figure.text(left + width + 1.6 * tick_w, y, f"{tick:g}", fontsize=fontsize, va="center")
    if label:
        figure.text(left + width * 3.6, bottom + height / 2, mapping.label, fontsize=fontsize + 1, va="center",
                    rotation=90)


def _draw_uniformity_bar(figure: Figure, check: Check, rect: tuple[float, float, float, float]) -> None:
    """The seed's uniformity bar in ``rect`` (figure fractions): U_o filled from 0 (blue when met, red when not),
    the minimum as a black line, the scale 0 … 1 under it. Drawn as figure artists, not an Axes (no tick
    machinery: a tenth of the time)."""
    left, bottom, width, height = rect
    value, limit = min(max(check.value, 0.0), 1.0), float(check.limit or 0.0)
    transform = figure.transFigure
    figure.add_artist(Rectangle((left, bottom), width * value, height, transform=transform, linewidth=0,
                                facecolor=uniformity_color(check.value, limit)))
    figure.add_artist(Rectangle((left, bottom), width, height, transform=transform, fill=False, linewidth=0.8))
    figure.add_artist(Line2D([left + width * limit] * 2, [bottom - 0.15 * height, bottom + 1.15 * height],
                             transform=transform, color="black", linewidth=1.8))
    for tick in (0.0, 0.2, 0.4, 0.6, 0.8, 1.0):
        figure.text(left + width * tick, bottom - 0.3 * height, f"{tick:.1f}", fontsize=7, ha="center", va="top")
    figure.text(left, bottom + 1.4 * height, f"uniformity U_o = {check.value:.2f} (minimum {limit:.2f}: black line)",
                fontsize=8, va="bottom")


def surface_figure(s: SurfaceEvaluation, scene: Scene | None = None, *, label: str | None = None,
                   dpi: float = DPI) -> Figure:
    """A surface's plan as a figure of its own (:func:`draw_surface_plan`), sized by :func:`surface_figure_size`
    (save it within :func:`plot_style` for the PNG's very pixels: its text was measured so)."""
    figure = Canvas(Figure(figsize=surface_figure_size(s), dpi=dpi)).figure  # clabel measures with it
    with plot_style():
        draw_surface_plan(figure, s, scene, label=label)
    return figure


# Fixed layout of the overview sheet [inches].
CELL_W_IN, CELL_H_IN = 4.4, 3.3
CELL_TITLE_IN, CELL_LEFT_IN, CELL_RIGHT_IN, CELL_BOTTOM_IN = 0.45, 0.55, 0.8, 0.45
ROW_IN = 0.2
"""Height the overview gives each table row [in] …"""
TABLE_ROW_IN = 0.17
"""… of which the row's cell takes this [in]."""
TABLE_FONT_PT = 8.0
CELL_PAD_IN = 0.05
"""Space left and right of a table cell's text [in]."""
CHAR_EM = 0.6
"""Width of the widest average character of a table column (DejaVu Sans digits: 0.64 em) [em], for column widths."""


@plot_style()  # its tick labels are measured while it is made
def overview_figure(evaluation: Evaluation, title: str = "", glare: Sequence[Glare] = (),
                    scene: Scene | None = None) -> Figure:
    """All surfaces side by side (each in its own colour mapping, in room coordinates, with the luminaires of
    ``scene``) above the compliance table; the title's room verdict includes the observers' UGR verdicts
    (``glare``)."""
    count = len(evaluation.surfaces)
    columns = min(4, max(count, 1))
    rows = math.ceil(count / columns)
    heading_in = 0.7
    table_in = ROW_IN * (count + 1) + 0.3
    fw, fh = CELL_W_IN * columns, heading_in + CELL_H_IN * rows + table_in
    figure = Figure(figsize=(fw, fh), dpi=OVERVIEW_DPI)
    labels = surface_labels([s.surface for s in evaluation.surfaces])
    for index, (s, label) in enumerate(zip(evaluation.surfaces, labels, strict=True)):
        left = CELL_W_IN * (index % columns) + CELL_LEFT_IN
        top = fh - heading_in - CELL_H_IN * (index // columns) - CELL_TITLE_IN
        w, h = _plan_box(s, plan_geometry(s.surface), CELL_W_IN - CELL_LEFT_IN - CELL_RIGHT_IN,
                         CELL_H_IN - CELL_TITLE_IN - CELL_BOTTOM_IN)
        ax = figure.add_axes((left / fw, (top - h) / fh, w / fw, h / fh))
        mapping = surface_mapping_of(s)
        draw_plan(ax, s, scene, mapping=mapping, isolux=False, values=False, luminaire_labels=False, ticks=4,
                  tick_fontsize=7)
        ax.set_xlabel(ax.get_xlabel(), fontsize=7)
        ax.set_ylabel(ax.get_ylabel(), fontsize=7)
        draw_colour_bar(figure, mapping, ((left + w + 0.1) / fw, (top - h) / fh, 0.12 / fw, h / fh), fontsize=7,
                        label=False)
        figure.text((left + w / 2) / fw, (top + 0.08) / fh, f"{label}: {s.verdict or 'no requirement'}",
                    fontsize=9, ha="center", va="bottom", color=VERDICT_COLORS[s.verdict])
    _draw_table(figure, evaluation, labels, (0.02, 0.0, 0.96, table_in / fh))
    room = room_text(evaluation, glare)
    figure.text(0.5, 1 - 0.1 / fh, f"{title}\n{room}" if title else room, ha="center", va="top", fontsize=12,
                color=VERDICT_COLORS[room_verdict(evaluation, glare)])
    return figure


def _draw_table(figure: Figure, evaluation: Evaluation, labels: Sequence[str],
                rect: tuple[float, float, float, float]) -> None:
    """The compliance table (:func:`.summary.summary_rows`, surfaces by their labels) centred at the top of
    ``rect`` (figure fractions): ruled cells, headings centred, cells left-aligned, the verdicts in their colours
    and the informative columns grey. Plain texts and one set of lines, each column as wide as its longest text
    at :data:`CHAR_EM` (matplotlib's ``Axes.table`` measured every cell: 1.6 s of the overview's 2.4 s)."""
    cells = [(label, *row[1:]) for label, row in zip(labels, summary_rows(evaluation), strict=True)]
    if not cells:
        return
    fw, fh = figure.get_size_inches()
    left, bottom, width, height = rect
    columns = SUMMARY_COLUMNS
    informative = range(len(columns) - 1 - len(INFORMATIVE_COLUMNS), len(columns) - 1)
    widths = np.array([max(map(len, column)) * CHAR_EM * TABLE_FONT_PT / 72 + 2 * CELL_PAD_IN
                       for column in zip(columns, *cells, strict=True)]) / fw
    xs = left + (width - widths.sum()) / 2 + np.concatenate([[0.0], np.cumsum(widths)])
    ys = bottom + height - TABLE_ROW_IN / fh * np.arange(len(cells) + 2)
    rules = [((xs[0], y), (xs[-1], y)) for y in ys] + [((x, ys[0]), (x, ys[-1])) for x in xs]
    figure.add_artist(LineCollection(rules, colors="black", linewidths=0.8, transform=figure.transFigure))
    middles = (ys[:-1] + ys[1:]) / 2
    for n, heading in enumerate(columns):
        figure.text((xs[n] + xs[n + 1]) / 2, middles[0], heading, fontsize=TABLE_FONT_PT, ha="center", va="center")
    for row, (s, texts) in enumerate(zip(evaluation.surfaces, cells, strict=True), start=1):
        for n, text in enumerate(texts):
            color = (VERDICT_COLORS[s.verdict] if n == len(columns) - 1 else
                     VERDICT_COLORS[None] if n in informative else "black")
            figure.text(xs[n] + CELL_PAD_IN / fw, middles[row], text, fontsize=TABLE_FONT_PT, va="center",
                        color=color)


def png_bytes(figure: Figure) -> bytes:
    """The figure encoded as PNG, at its own resolution (:func:`.png.encode_png`)."""
    canvas = Canvas(figure)
    with plot_style():
        canvas.draw()
    return encode_png(np.asarray(canvas.buffer_rgba())[..., :3], figure.dpi)[0]
