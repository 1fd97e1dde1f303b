"""False-colour plans in room coordinates: where the cells, ticks and luminaire symbols land, the scale, the value
grid, partial grids, the title block, isolux smoothing and PNG rendering."""

from __future__ import annotations

import dataclasses
import io
import math

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PathCollection
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator, ScalarFormatter
from numpy.testing import assert_allclose
from PIL import Image

from kido_warp.evaluation import evaluate
from kido_warp.evaluation.plan import (
    TICK_GID,
    TICK_STEPS,
    draw_luminaires,
    plan_geometry,
    round_ticks,
    set_top_view,
    top_view,
)
from kido_warp.evaluation.plots import (
    ISOLUX_NOISE_FRACTION,
    TITLE_GID,
    VALUE_GID,
    _smoothed,
    draw_surface_plan,
    overview_figure,
    png_bytes,
    surface_figure,
    value_grid,
)
from kido_warp.evaluation.summary import SUMMARY_COLUMNS, error_text
from kido_warp.evaluation.verdict import COVERAGE_K
from kido_warp.result import SimulationResult
from kido_warp.scene.builder import SceneBuilder

NU, NV = 5, 3
CYL_NU, CYL_NV = 6, 2
NOISE_RTOL = 0.1
"""Residual noise after smoothing vs the Gaussian formula noise / (2√π·s): the formula holds to a few % for
s ≳ 2 cells; the sampled std over 300 × 300 points scatters by ~0.5 %."""
COORD_ATOL = 1e-9
"""Plan coordinates are the surfaces' own world coordinates, up to float arithmetic [m]."""


def build_scene():
    return (SceneBuilder(task="34.2")
            .add_rect_grid("kido_rect_workspace_desk", (1, 0.8, 2), (3, 0.8, 2), (1, 0.8, 1), (NU, NV))
            .add_cyl_grid("kido_cyl_activity_person", (2, 1.2, 1), 0.4, 0.3, (CYL_NU, CYL_NV))
            # faces +x (east) at x = 0.01: the west wall, seen facing west, with north (−z) to the right
            .add_rect_grid("kido_rect_wall_west", (0.01, 0, 3), (0.01, 0, 0), (0.01, 3, 3), (4, 3))
            .add_point_light("above_desk", (2.2, 2.8, 1.5), 1000.0)
            .add_point_light("beside", (5.0, 2.8, 1.5), 1000.0)
            .add_point_light("behind_wall", (-1.0, 2.0, 1.0), 1000.0)
            .build())


def evaluated(scene, E=None):
    E = np.arange(scene.point_count, dtype=float) * 10 + 100 if E is None else E  # distinct: orientation shows
    return evaluate(scene, SimulationResult(E, 0.01 * E, E, scene.surface_offsets()))


@pytest.fixture(scope="module")
def scene():
    return build_scene()


@pytest.fixture(scope="module")
def evaluation(scene):
    return evaluated(scene)


def mesh_centres(mesh) -> np.ndarray:
    """Cell centres of a QuadMesh, shape [M, N, 2] (the mesh's array is [M, N])."""
    corners = mesh.get_coordinates()
    return 0.25 * (corners[:-1, :-1] + corners[1:, :-1] + corners[:-1, 1:] + corners[1:, 1:])


def symbols(ax) -> np.ndarray:
    """Positions of the luminaire symbols (the circles: the first scatter) drawn in ``ax``."""
    return next(c for c in ax.collections if isinstance(c, PathCollection)).get_offsets()


def test_a_horizontal_plan_is_the_top_view_in_room_coordinates(evaluation) -> None:
    desk = evaluation.surfaces[0]
    plan = draw_surface_plan(Figure(figsize=(7, 5)), desk)
    assert plan.ax.get_xlim() == pytest.approx((1.0, 3.0))  # the desk's x extent, east to the right
    assert plan.ax.get_ylim() == pytest.approx((2.0, 1.0))  # its z extent, z growing downward: north up
    assert_allclose(mesh_centres(plan.mesh).reshape(-1, 2), desk.surface.points[:, [0, 2]], atol=COORD_ATOL)
    assert_allclose(plan.mesh.get_array().reshape(NU, NV), desk.E_lux.reshape(NU, NV))  # cell (i, j): point i·nv + j


def test_a_wall_is_an_elevation_seen_from_the_room(evaluation) -> None:
    wall = evaluation.surfaces[2]
    plan = draw_surface_plan(Figure(figsize=(7, 5)), wall)
    assert plan.ax.get_xlim() == pytest.approx((3.0, 0.0))  # z falls to the right: north is to the right
    assert plan.ax.get_ylim() == pytest.approx((0.0, 3.0))  # height upward
    assert "north" in plan.ax.get_xlabel() and plan.ax.get_xlabel().startswith("z")
    assert_allclose(mesh_centres(plan.mesh).reshape(-1, 2), wall.surface.points[:, [2, 1]], atol=COORD_ATOL)


def test_a_cylinder_is_unrolled_by_azimuth_with_the_top_ring_on_top(evaluation) -> None:
    person = evaluation.surfaces[1]
    plan = draw_surface_plan(Figure(figsize=(7, 4)), person)
    assert plan.ax.get_xlim() == pytest.approx((0.0, 360.0))
    assert plan.ax.get_ylim() == pytest.approx((1.2, 1.6))  # bottom and top ring heights [m]
    offset = person.surface.points - (2, 1.2, 1)
    azimuth = np.degrees(np.arctan2(offset[:, 0], offset[:, 2])) % 360  # from +Z toward +X
    assert_allclose(mesh_centres(plan.mesh).reshape(-1, 2), np.column_stack([azimuth, person.surface.points[:, 1]]),
                    atol=1e-9)
    renderer = FigureCanvasAgg(plan.ax.figure).get_renderer()
    below = sorted((t.get_window_extent(renderer).x0, t.get_text()) for t in plan.ax.texts  # under the plan
                   if t.get_gid() == TICK_GID and t.get_window_extent(renderer).y1 < plan.ax.bbox.y0)
    labels = [text for _, text in below]
    assert labels[:4] == ["0°\nS", "90°\nE", "180°\nN", "270°\nW"]  # azimuth 0 faces +Z: south


def test_luminaire_symbols_sit_at_their_plan_positions(scene, evaluation) -> None:
    desk, wall = evaluation.surfaces[0], evaluation.surfaces[2]
    plan = draw_surface_plan(Figure(figsize=(7, 5)), desk, scene)
    assert_allclose(symbols(plan.ax), [[2.2, 1.5]])  # "beside" lies outside the desk, "behind_wall" too
    assert [t.get_text() for t in plan.ax.texts if t.get_text() == "above_desk"] == ["above_desk"]
    plan = draw_surface_plan(Figure(figsize=(7, 5)), wall, scene)
    drawn = {t.get_text() for t in plan.ax.texts}
    assert "above_desk, beside" in drawn and "behind_wall" not in drawn  # same (z, y): one symbol; behind: none
    assert_allclose(symbols(plan.ax), [[1.5, 2.8]])


def test_room_plan_helpers_for_the_report(scene) -> None:
    figure = Figure()
    ax = figure.add_axes((0.1, 0.1, 0.8, 0.8))
    ax.set(xlim=(0, 6), ylim=(0, 5))
    set_top_view(ax)
    assert ax.yaxis_inverted()
    assert draw_luminaires(ax, scene, top_view, aiming=True) == 2  # behind_wall (x = −1) lies outside the room
    assert_allclose(symbols(ax), [[2.2, 1.5], [5.0, 1.5]])


def test_the_colour_scale_covers_the_surfaces_range(scene) -> None:
    E = np.full(scene.point_count, 100.0)
    E[scene.surface_offsets()[2]] = 824.0  # one hot spot on the wall (requirement 150 lx: thesis top 300 lx)
    wall = evaluated(scene, E).surfaces[2]
    plan = draw_surface_plan(Figure(figsize=(7, 5)), wall)
    assert plan.mapping.ticks[-1] >= 824.0  # the colour bar's top
    assert "1000" in {t.get_text() for t in plan.ax.figure.texts}  # its top tick
    assert plan.mesh.norm(824.0) < 1.0  # the hot spot is not clamped


def test_value_grid_is_the_en_12464_grid_of_the_simulated_values() -> None:
    desk = ("kido_rect_workspace_desk", (1, 0.8, 2), (3, 0.8, 2), (1, 0.8, 1), (41, 21))  # no EN point on an edge
    scene = SceneBuilder(task="34.2").add_rect_grid(*desk).build()
    points = scene.points()
    s = evaluated(scene, 300 + 100 * points[:, 0] + 10 * points[:, 2]).surfaces[0]
    ps, pt, values = value_grid(s)
    assert values.shape == (7, 4)  # d = 2 m: p = 0.2·5^log10(2) = 0.324 m, ⌈2/0.324⌉ = 7 by ⌈1/0.324⌉ = 4
    where = np.array([1, 0.8, 2]) + ps.ravel()[:, None] * (2, 0, 0) + pt.ravel()[:, None] * (0, 0, -1)
    nearest = np.argmin(np.linalg.norm(points[None] - where[:, None], axis=2), axis=1)  # the cell holding it
    assert_allclose(values.ravel(), s.E_lux[nearest])
    coarse = evaluated(build_scene()).surfaces[0]
    assert value_grid(coarse)[2].shape == (NU, NV)  # coarser than the EN grid: its own cells


def test_values_are_printed_when_legible(evaluation) -> None:
    desk = evaluation.surfaces[0]
    plan = draw_surface_plan(Figure(figsize=(7, 5)), desk)
    printed = sorted(float(t.get_text()) for t in plan.ax.texts if t.get_gid() == VALUE_GID)
    assert printed == sorted(desk.E_lux.round())
    small = draw_surface_plan(Figure(figsize=(2.5, 2)), desk)  # no room for digits: none rather than tiny
    assert not [t for t in small.ax.texts if t.get_gid() == VALUE_GID]


def test_a_partial_grid_renders_its_cells_and_blanks_the_rest(scene) -> None:
    full = scene.surfaces[0]
    cells = np.array([0, 1, 2, 4, 5, 9, 14])
    partial = dataclasses.replace(full, points=full.points[cells], normals=full.normals[cells], cells=cells)
    ring = dataclasses.replace(scene, surfaces=[partial])
    E = np.array([100.0, 200, 300, 400, 500, 600, 9000])
    s = evaluated(ring, E).surfaces[0]
    plan = draw_surface_plan(Figure(figsize=(7, 5)), s)
    array = plan.mesh.get_array().reshape(NU, NV)
    assert_allclose(array.compressed(), E)
    assert np.ma.getmaskarray(array).sum() == NU * NV - len(cells)
    colours = plan.mesh.to_rgba(plan.mesh.get_array()).reshape(NU, NV, 4)
    assert np.all(colours[np.ma.getmaskarray(array), 3] == 0)  # blank (the hatched background shows), not 0 lx
    assert np.all(colours[~np.ma.getmaskarray(array), 3] == 1)
    assert plan.mapping.ticks[-1] >= 9000  # the scale is the surface's own cells' range
    with Image.open(io.BytesIO(png_bytes(surface_figure(s)))) as png:
        assert png.format == "PNG"


def test_title_block_gives_verdict_statistics_with_error_bars_and_checks(evaluation) -> None:
    desk = evaluation.surfaces[0]
    texts = [t.get_text() for t in surface_figure(desk).texts if t.get_gid() == TITLE_GID]
    assert texts[0] == f"Desk: {desk.verdict}"
    m = desk.metrics
    assert f"Ē = {m.E_avg:.1f} ± " in texts[2] and f"E_max = {m.E_max:.1f} ± " in texts[2] and "(±2σ)" in texts[2]
    assert texts[3].startswith("Required: Ē_m,r ≥ 500 lx: ") and "U_o ≥ " in texts[3]
    assert texts[4].startswith("Informative: Ē_m,m ≥ 1000 lx: not reached")  # no failure: it is not required


def test_pngs_render(scene, evaluation) -> None:
    for figure in (surface_figure(evaluation.surfaces[1], scene),
                   overview_figure(evaluation, "room.gltf", scene=scene)):
        with Image.open(io.BytesIO(png_bytes(figure))) as png:
            assert png.format == "PNG" and min(png.size) > 200
    overview = overview_figure(evaluation)
    assert sum(len(ax.collections) for ax in overview.axes) >= 3  # a plan per surface
    texts = [t.get_text() for t in overview.texts]
    for heading in SUMMARY_COLUMNS:  # the compliance table: its headings once, a row per surface
        assert texts.count(heading) == 1
    for s in evaluation.surfaces:
        assert f"{s.metrics.E_avg:.1f} ± {error_text(COVERAGE_K * s.metrics.stderr_avg)}" in texts


def test_plan_geometry_refuses_a_surface_without_a_frame(evaluation) -> None:
    bare = dataclasses.replace(evaluation.surfaces[0].surface, frame={})
    with pytest.raises(ValueError, match="no frame"):
        plan_geometry(bare)


def test_isolux_smoothing_leaves_the_asked_noise() -> None:
    rng = np.random.default_rng(0)
    noise, spacing = 20.0, 50.0
    s = noise / (2 * math.sqrt(math.pi) * ISOLUX_NOISE_FRACTION * spacing)
    assert s > 2  # the regime where the continuous formula holds
    smoothed = _smoothed(noise * rng.standard_normal((300, 300)), noise, spacing, wrap=False)
    interior = smoothed[20:-20, 20:-20]
    assert_allclose(interior.std(), ISOLUX_NOISE_FRACTION * spacing, rtol=NOISE_RTOL)


def test_isolux_smoothing_keeps_ramps_and_skips_converged_grids() -> None:
    ramp = np.add.outer(np.arange(40.0), 2 * np.arange(60.0))
    assert_allclose(_smoothed(ramp, 20.0, 50.0, wrap=False)[8:-8, 8:-8], ramp[8:-8, 8:-8], atol=1e-9)
    assert _smoothed(ramp, 0.0, 50.0, wrap=False) is ramp  # exact results are drawn as they are
    ring = np.tile(np.sin(np.linspace(0, 2 * np.pi, 48, endpoint=False)), (10, 1))
    smoothed = _smoothed(ring, 5.0, 0.5, wrap=True)
    assert_allclose(np.roll(smoothed, 7, axis=1), _smoothed(np.roll(ring, 7, axis=1), 5.0, 0.5, wrap=True),
                    atol=1e-12)  # around a cylinder no column is an edge


@pytest.mark.parametrize(("lo", "hi", "count"), [(0.0, 6.0, 7), (0.0, 3.0, 4), (-1.25, 2.5, 7), (1.2, 1.6, 7)])
def test_plan_ticks_are_those_a_matplotlib_axis_draws(lo, hi, count) -> None:
    figure = Figure()
    ax = figure.add_axes((0.1, 0.1, 0.8, 0.8), xlim=(lo, hi))
    ax.xaxis.set_major_locator(MaxNLocator(count, steps=TICK_STEPS))
    ax.xaxis.set_major_formatter(ScalarFormatter(useOffset=False))
    FigureCanvasAgg(figure).draw()
    drawn = [(tick.get_loc(), tick.label1.get_text()) for tick in ax.xaxis._update_ticks()]  # those in view
    values, labels = round_ticks(lo, hi, count)
    assert list(zip(values, labels, strict=True)) == drawn
