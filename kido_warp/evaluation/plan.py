"""Plans of measuring surfaces in room coordinates: where each grid cell lies on paper, and the luminaire symbols.

Room coordinates are the scene's world coordinates (glTF: Y up, metres; docs/conventions.md), with the compass of
:mod:`kido_warp.evaluation.labels` (−Z north, +X east). Three kinds of plan:

- **plan** (a horizontal surface: workspace, ceiling, a floor band): the top view, x to the right (east) and z
  downward (north up), so the z axis of the plot runs from the room's largest z at the bottom to its smallest at the
  top. A ceiling is drawn the same way (a reflected ceiling plan: as seen from below, mirrored onto the floor plan).
- **elevation** (a vertical surface: a wall): as seen from inside the room, facing the surface (against its normal):
  the horizontal room axis closest to the viewer's right to the right, height y upward. An axis whose coordinate
  falls to the right is drawn inverted, so the ticks are always the room's coordinates.
- **unrolled** (a cylinder): azimuth in degrees from its local +Z toward +X to the right (the compass direction the
  points face is written under 0°, 90°, 180°, 270° when those lie on a compass point), height y upward, top ring
  on top.

A surface tilted between horizontal and vertical is drawn as the plan or elevation it is closer to (its cells
projected onto it). A grid point at parameters (s, t) ∈ [0, 1]² (s along i, t along j) lies on paper at
``origin + s·du + t·dv``: :class:`PlanGeometry` holds that affine map, so cell corners, centres and the EN 12464-1
grid points all follow from it.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from matplotlib import rcParams
from matplotlib.axes import Axes
from matplotlib.lines import TICKDOWN, TICKLEFT, Line2D
from matplotlib.ticker import MaxNLocator, ScalarFormatter
from numpy.typing import NDArray

from kido_warp.evaluation.canvas import StringTextRendererAgg
from kido_warp.evaluation.labels import compass_side
from kido_warp.scene.model import MeasuringSurface, Scene

PlanKind = Literal["plan", "elevation", "unrolled"]
ToPlane = Callable[[NDArray[np.float64]], NDArray[np.float64]]
"""Maps world points [N, 3] to plan coordinates [N, 2]; rows of points that are not to be drawn are NaN."""

HORIZONTAL_NORMAL = math.cos(math.radians(45.0))
"""A rectangle whose normal's |y| reaches this (within 45° of vertical) is drawn as a plan, else as an elevation."""
SAME_SYMBOL_M = 0.05
"""Luminaires closer than this on paper [plan units] share one symbol and one label …"""
SAME_SYMBOL = 0.04
"""… as do those closer than this fraction of the plan's width and height (their labels would collide)."""
AIMING_MIN = 0.1
"""Smallest in-plane component of a luminaire's unit axis drawn as an aiming line (about 6° of tilt)."""
AIMED_KINDS = ("photometric", "spot")
"""Luminaire kinds with an aiming direction (a point light shines alike everywhere)."""
AIMING_LENGTH = 0.4
"""Length of the aiming line per unit in-plane component [plan units, m]."""
SYMBOL_SIZE = 9.0
"""Diameter of a luminaire symbol [pt]."""
TICK_STEPS = (1, 2, 2.5, 5, 10)
"""Tick spacings (times a power of ten) on the plans' metre axes."""
_AXIS_NAMES = ("x", "y", "z")
TICK_GID = "kido-tick"
"""``gid`` of the plans' tick labels."""


@dataclass(frozen=True)
class PlanGeometry:
    """Where a surface's grid lies on its plan: the affine map from grid parameters to plan coordinates.

    Attributes:
        kind: "plan", "elevation" or "unrolled" (module docstring).
        origin: Plan coordinates of grid parameters (0, 0), shape [2].
        du: Plan displacement from s = 0 to s = 1 (along i), shape [2].
        dv: Plan displacement from t = 0 to t = 1 (along j), shape [2].
        xlabel: Horizontal axis label.
        ylabel: Vertical axis label.
        invert_x: The horizontal axis runs from large to small values.
        invert_y: The vertical axis runs from small values at the top to large at the bottom.
        equal_aspect: One metre is as long horizontally as vertically (False for unrolled cylinders).
        to_plane: Luminaire positions to plan coordinates (NaN: behind the surface, not drawn).
        xticks: Fixed horizontal ticks and their labels (cylinders: compass directions), None: automatic.
    """

    kind: PlanKind
    origin: NDArray[np.float64]
    du: NDArray[np.float64]
    dv: NDArray[np.float64]
    xlabel: str
    ylabel: str
    invert_x: bool
    invert_y: bool
    equal_aspect: bool
    to_plane: ToPlane
    xticks: tuple[tuple[float, ...], tuple[str, ...]] | None = None

    def at(self, s: NDArray[np.float64], t: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Plan coordinates (x, y) of grid parameters (s, t), each of the broadcast shape."""
        s, t = np.asarray(s, dtype=np.float64), np.asarray(t, dtype=np.float64)
        return (self.origin[0] + s * self.du[0] + t * self.dv[0], self.origin[1] + s * self.du[1] + t * self.dv[1])

    def corners(self, nu: int, nv: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Plan coordinates of the cell corners of an nu × nv grid, each shape [nu + 1, nv + 1]."""
        return self.at(*np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1), indexing="ij"))

    def centres(self, nu: int, nv: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Plan coordinates of the cell centres of an nu × nv grid, each shape [nu, nv]."""
        return self.at(*np.meshgrid((np.arange(nu) + 0.5) / nu, (np.arange(nv) + 0.5) / nv, indexing="ij"))

    @property
    def limits(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """(xmin, xmax), (ymin, ymax) of the surface on the plan."""
        x, y = self.corners(1, 1)
        return (float(x.min()), float(x.max())), (float(y.min()), float(y.max()))

    def set_axes(self, ax: Axes, *, ticks: int = 7, fontsize: float | None = None) -> None:
        """Limits (the surface's extent), orientation, labels and ticks (at most about ``ticks`` per axis, at
        round values; their labels ``fontsize`` [pt], None: rcParams' tick label size) of ``ax`` for this plan.

        The ticks are drawn by :func:`draw_ticks` as a few artists of the axes, not by its axis (which would
        make a ``Tick`` of two lines and two texts per tick at every draw); the axis labels keep their place
        below and left of the tick labels."""
        (x0, x1), (y0, y1) = self.limits
        ax.set_xlim((x1, x0) if self.invert_x else (x0, x1))
        ax.set_ylim((y1, y0) if self.invert_y else (y0, y1))
        ax.set_aspect("equal" if self.equal_aspect else "auto", adjustable="box")
        ax.set_xlabel(self.xlabel)
        ax.set_ylabel(self.ylabel)
        x_ticks = self.xticks if self.xticks is not None else round_ticks(x0, x1, ticks)
        draw_ticks(ax, x_ticks, round_ticks(y0, y1, ticks), fontsize=fontsize)

    @property
    def size(self) -> tuple[float, float]:
        """Width and height of the surface on the plan [plan units]."""
        (x0, x1), (y0, y1) = self.limits
        return x1 - x0, y1 - y0


def round_ticks(lo: float, hi: float, count: int) -> tuple[tuple[float, ...], tuple[str, ...]]:
    """At most about ``count`` ticks at round values (:data:`TICK_STEPS`) within [lo, hi] and their labels, as
    an axis of matplotlib would place and write them (``MaxNLocator``, ``ScalarFormatter`` without an offset)."""
    values = MaxNLocator(count, steps=TICK_STEPS).tick_values(lo, hi)
    formatter = ScalarFormatter(useOffset=False)
    formatter.set_scientific(False)
    formatter.create_dummy_axis()
    formatter.axis.set_view_interval(lo, hi)
    labels = formatter.format_ticks(values)
    slack = 1e-10 * max(hi - lo, 1e-300)
    inside = [(float(v), t) for v, t in zip(values, labels, strict=True) if lo - slack <= v <= hi + slack]
    return tuple(v for v, _ in inside), tuple(t for _, t in inside)


@functools.cache
def _measuring_renderer(dpi: float) -> StringTextRendererAgg:
    """A renderer that only measures texts at ``dpi`` (as the PNGs' canvas does: the rasterisation it measures with
    is the one the canvas then draws)."""
    return StringTextRendererAgg(1, 1, dpi)


def draw_ticks(ax: Axes, x: tuple[Sequence[float], Sequence[str]], y: tuple[Sequence[float], Sequence[str]], *,
               fontsize: float | None = None) -> None:
    """Ticks of ``ax`` at plan coordinates ``x`` (bottom) and ``y`` (left), each (values, labels), drawn as
    matplotlib's axes draw them by default (outward marks, labels at rcParams' pad and size) but as one marker
    line per axis and a text per label, made once; the axis itself gets no ticks, and its labels' pads are
    widened by the tick labels' extent [pt], so they sit where the axis would have put them."""
    ax.set_xticks([])
    ax.set_yticks([])
    dpi = ax.get_figure(root=True).dpi
    renderer = _measuring_renderer(dpi)
    for axis, (values, labels), marker in ((ax.xaxis, x, TICKDOWN), (ax.yaxis, y, TICKLEFT)):
        name = axis.axis_name
        size, width = (rcParams[f"{name}tick.major.{k}"] for k in ("size", "width"))
        pad = rcParams[f"{name}tick.major.pad"] + size  # [pt], as matplotlib's outward ticks
        transform = ax.get_xaxis_transform() if name == "x" else ax.get_yaxis_transform()
        at = (list(values), [0.0] * len(values)) if name == "x" else ([0.0] * len(values), list(values))
        ax.add_line(Line2D(*at, transform=transform, linestyle="none", marker=marker, markersize=size,
                           markeredgewidth=width, color=rcParams[f"{name}tick.color"], clip_on=False, zorder=2.5))
        text_transform, va, ha = (ax.get_xaxis_text1_transform(pad) if name == "x" else
                                  ax.get_yaxis_text1_transform(pad))
        colour = rcParams[f"{name}tick.labelcolor"]
        colour = rcParams[f"{name}tick.color"] if colour == "inherit" else colour
        extent = 0.0
        for (px, py), label in zip(zip(*at, strict=True), labels, strict=True):
            text = ax.text(px, py, label, transform=text_transform, va=va, ha=ha, gid=TICK_GID, clip_on=False,
                           fontsize=fontsize or rcParams[f"{name}tick.labelsize"], color=colour)
            box = text.get_window_extent(renderer)
            extent = max(extent, box.height if name == "x" else box.width)
        axis.labelpad = rcParams["axes.labelpad"] + (pad + extent * 72 / dpi if labels else 0.0)


def direction_name(direction: NDArray[np.float64]) -> str | None:
    """The compass direction ("East", "North-west", …) a horizontal world direction points to; None if vertical."""
    return compass_side(-np.asarray(direction, dtype=np.float64))


def top_view(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """World points [N, 3] to the room's top view [N, 2]: (x, z); draw it with :func:`set_top_view`."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return p[:, [0, 2]].copy()


def set_top_view(ax: Axes) -> None:
    """Orient ``ax`` as the room's top view (north up: z grows downward), one metre equally long both ways."""
    ax.set_aspect("equal", adjustable="box")
    if not ax.yaxis_inverted():
        ax.invert_yaxis()
    ax.set_xlabel("x [m] (east →)")
    ax.set_ylabel("z [m] (north ↑)")


def plan_geometry(surface: MeasuringSurface) -> PlanGeometry:
    """How ``surface`` is drawn in room coordinates (module docstring).

    Raises:
        ValueError: The surface's frame lacks the corners (rect) or rings (cyl) it is drawn from.
    """
    frame = surface.frame
    if surface.shape == "cyl" and {"top", "bottom", "radius", "axis_x", "axis_z"} <= frame.keys():
        return _unrolled(surface)
    if surface.shape == "rect" and {"p00", "p10", "p01"} <= frame.keys():
        return _flat(surface)
    raise ValueError(f"{surface.name}: no frame to draw it in room coordinates")


def _flat(surface: MeasuringSurface) -> PlanGeometry:
    p00, p10, p01 = (np.asarray(surface.frame[k], dtype=np.float64) for k in ("p00", "p10", "p01"))
    normal = np.cross(p10 - p00, p01 - p00)
    normal /= np.linalg.norm(normal)
    if abs(normal[1]) >= HORIZONTAL_NORMAL:
        axes, kind, invert_x, invert_y = (0, 2), "plan", False, True
        xlabel, ylabel = "x [m] (east →)", "z [m] (north ↑)"
    else:
        right = np.cross(-normal, [0.0, 1.0, 0.0])  # facing the surface (against its normal), y up
        horizontal = 0 if abs(right[0]) >= abs(right[2]) else 2
        axes, kind, invert_x, invert_y = (horizontal, 1), "elevation", bool(right[horizontal] < 0), False
        towards = direction_name(right)
        xlabel = f"{_AXIS_NAMES[horizontal]} [m]" + (f" ({towards.lower()} →)" if towards else "")
        ylabel = "height y [m]"
    index = list(axes)

    def to_plane(points: NDArray[np.float64]) -> NDArray[np.float64]:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        plane = p[:, index].copy()
        plane[(p - p00) @ normal <= 0] = np.nan  # behind the surface (or in it): not drawn
        return plane

    return PlanGeometry(kind, p00[index], (p10 - p00)[index], (p01 - p00)[index], xlabel, ylabel, invert_x,
                        invert_y, True, to_plane)


def _unrolled(surface: MeasuringSurface) -> PlanGeometry:
    frame = surface.frame
    top, bottom = np.asarray(frame["top"], dtype=np.float64), np.asarray(frame["bottom"], dtype=np.float64)
    axis_x, axis_z = np.asarray(frame["axis_x"], dtype=np.float64), np.asarray(frame["axis_z"], dtype=np.float64)
    axis = top - bottom
    axis /= np.linalg.norm(axis)
    vertical = abs(axis[1]) >= HORIZONTAL_NORMAL
    height = (lambda p: p[..., 1]) if vertical else (lambda p: (p - bottom) @ axis)
    h_top, h_bottom = float(height(top)), float(height(bottom))
    degrees = np.arange(0.0, 361.0, 90.0)
    names = [direction_name(math.sin(a) * axis_x + math.cos(a) * axis_z) for a in np.radians(degrees)]
    labels = tuple(f"{d:g}°" + (f"\n{_abbreviation(n)}" if n and vertical else "") for d, n in
                   zip(degrees, names, strict=True))

    def to_plane(points: NDArray[np.float64]) -> NDArray[np.float64]:
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3) - bottom
        azimuth = np.degrees(np.arctan2(p @ axis_x, p @ axis_z)) % 360.0
        return np.column_stack([azimuth, np.full(len(p), max(h_top, h_bottom))])  # on the top edge

    ylabel = "height y [m]" if vertical else "along the axis from the bottom ring [m]"
    return PlanGeometry("unrolled", np.array([0.0, h_top]), np.array([360.0, 0.0]), np.array([0.0, h_bottom - h_top]),
                        "azimuth [°] from local +Z toward +X (direction faced)", ylabel, False, False,
                        False, to_plane, (tuple(degrees), labels))


def _abbreviation(direction: str) -> str:
    return "".join(word[0] for word in direction.split("-"))


def draw_luminaires(ax: Axes, scene: Scene, to_plane: ToPlane, *, labels: bool = True, aiming: bool = False,
                    fontsize: float = 7.0) -> int:
    """Draw each luminaire of ``scene`` as a symbol (a circle with a cross) at ``to_plane`` of its position, with
    its name; luminaires that meet on paper share a symbol and their names join. Points outside the axes' limits
    are clipped.

    Args:
        ax: The plan's axes (limits set).
        scene: The luminaires' scene.
        to_plane: World points [N, 3] to plan coordinates [N, 2], NaN rows not drawn (e.g. :func:`top_view`).
        labels: Write the names beside the symbols.
        aiming: Draw an arrow along each luminaire's aiming direction (its γ = 0 axis) where it is tilted (not for
            point lights, which have none).
        fontsize: Label size [pt].

    Returns:
        The number of symbols drawn.
    """
    if not scene.luminaires:
        return 0
    where = to_plane(np.array([lum.position for lum in scene.luminaires]))
    (x0, x1), (y0, y1) = sorted(ax.get_xlim()), sorted(ax.get_ylim())
    inside = np.all(np.isfinite(where), axis=1) & (where[:, 0] >= x0) & (where[:, 0] <= x1) & \
        (where[:, 1] >= y0) & (where[:, 1] <= y1)
    tolerance = np.maximum(SAME_SYMBOL * np.array([x1 - x0, y1 - y0]), SAME_SYMBOL_M)
    groups: dict[int, list[int]] = {}  # first member → members
    for k in np.flatnonzero(inside):
        near = [g for g in groups if np.all(np.abs(where[k] - where[g]) <= tolerance)]
        groups.setdefault(near[0] if near else int(k), []).append(int(k))
    if not groups:
        return 0
    first = np.array([where[members[0]] for members in groups.values()])
    ax.scatter(first[:, 0], first[:, 1], s=SYMBOL_SIZE**2, facecolors="white", edgecolors="black", linewidths=1.0,
               zorder=5, clip_on=False)
    ax.scatter(first[:, 0], first[:, 1], s=(0.7 * SYMBOL_SIZE) ** 2, marker="x", c="black", linewidths=1.0,
               zorder=6, clip_on=False)
    if aiming:
        ends = to_plane(np.array([lum.position + lum.axis for lum in scene.luminaires])) - where
        aimed = np.array([lum.kind in AIMED_KINDS for lum in scene.luminaires])
        for k in np.flatnonzero(inside & aimed & (np.hypot(ends[:, 0], ends[:, 1]) >= AIMING_MIN)):
            tip = where[k] + AIMING_LENGTH * ends[k]
            ax.annotate("", tip, where[k], arrowprops={"arrowstyle": "->", "color": "black", "lw": 1.0}, zorder=6)
    if labels:
        for (px, py), members in zip(first, groups.values(), strict=True):
            ax.annotate(", ".join(scene.luminaires[k].name for k in members), (px, py),  # above: values lie beside
                        xytext=(0.45 * SYMBOL_SIZE, 0.45 * SYMBOL_SIZE), textcoords="offset points", fontsize=fontsize,
                        va="bottom", zorder=7,
                        bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
                        annotation_clip=False)
    return len(groups)
