"""Surrounding and background areas derived around task areas (EN 12464-1:2021 §5.3): the bands' geometry against
analytic areas and distances, clipping to the room, neighbours, rotation, and the bundled office."""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import numpy as np
import pytest

from kido_warp.errors import KidoWarning
from kido_warp.scene.builder import SceneBuilder
from kido_warp.scene.gltf import load_scene
from kido_warp.scene.model import MeasuringSurface, Scene
from kido_warp.scene.surfaces import BAND_TYPES, grid_spacing
from kido_warp.scene.surroundings import BACKGROUND_WIDTH_M, SURROUNDING_WIDTH_M, add_surroundings
from kido_warp.scenes import scene_path

H = 0.8
"""Height of the test task areas [m]."""


def room(size: tuple[float, float] = (20.0, 20.0)) -> SceneBuilder:
    """A room size[0] × size[1] (x, z from 0) and 3 m high."""
    return SceneBuilder(task="34.2").add_room((size[0], 3.0, size[1]), floor=0.2, walls=0.5, ceiling=0.7)


def desk(builder: SceneBuilder, ident: str, x: float, z: float, a: float = 2.0, b: float = 1.0,
         angle_deg: float = 0.0) -> SceneBuilder:
    """A task area a × b facing up with its corner p00 at (x, z), its side a turned ``angle_deg`` from +x."""
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    u, v = np.array([c, 0.0, s]) * a, np.array([s, 0.0, -c]) * b  # u × v points up
    p00 = np.array([x, H, z])
    return builder.add_rect_grid(f"kido_rect_workspace_{ident}", p00, p00 + u, p00 + v, (4, 2))


def derived(scene: Scene) -> Scene:
    with warnings.catch_warnings():
        warnings.simplefilter("error", KidoWarning)
        return add_surroundings(scene)


def plan_distance(s: MeasuringSurface, xz: np.ndarray) -> np.ndarray:
    """Independent reference for a rectangular task area: max(|u'| − a/2, |v'| − b/2) in its own frame."""
    p00, p10, p01 = (np.asarray(s.frame[k])[[0, 2]] for k in ("p00", "p10", "p01"))
    u, v = p10 - p00, p01 - p00
    a, b = np.linalg.norm(u), np.linalg.norm(v)
    rel = xz - (p00 + (u + v) / 2)
    return np.maximum(np.abs(rel @ (u / a)) - a / 2, np.abs(rel @ (v / b)) - b / 2)


def cell_area(s: MeasuringSurface) -> float:
    p00, p10, p01 = (np.asarray(s.frame[k]) for k in ("p00", "p10", "p01"))
    return float(np.linalg.norm(np.cross(p10 - p00, p01 - p00))) / (s.resolution[0] * s.resolution[1])


def all_cells(s: MeasuringSurface) -> np.ndarray:
    """Every cell centre of the band's grid in plan (x, z), shape [nu * nv, 2]."""
    from kido_warp.scene.surfaces import rect_points

    points, _ = rect_points(s.frame["p00"], s.frame["p10"], s.frame["p01"], *s.resolution)
    return points[:, [0, 2]]


def assert_area(s: MeasuringSurface, exact: float, boundary_m: float) -> None:
    """The cells' area matches ``exact`` to within half a cell across the band's boundary (``boundary_m`` long)."""
    cell = math.sqrt(cell_area(s))
    assert abs(s.point_count * cell_area(s) - exact) <= boundary_m * cell, (s.name, s.point_count * cell_area(s))


def test_a_task_area_in_a_large_room_gets_both_bands_with_their_analytic_areas() -> None:
    scene = derived(desk(room(), "a", 8.0, 10.0).build())
    task, surrounding, background = scene.surfaces
    assert (surrounding.name, surrounding.type, surrounding.shape, surrounding.id, surrounding.task) == (
        "kido_rect_surrounding_a", "surrounding", "rect", "a", "34.2")
    assert (background.name, background.type) == ("kido_rect_background_a", "background")
    w, g = SURROUNDING_WIDTH_M, SURROUNDING_WIDTH_M + BACKGROUND_WIDTH_M
    # The grid covers the task area grown by the band's outer distance; spacing from the band's width (d = 0.5, 3 m).
    for band, outer, width in ((surrounding, w, SURROUNDING_WIDTH_M), (background, g, BACKGROUND_WIDTH_M)):
        np.testing.assert_allclose(band.frame["p00"], (8.0 - outer, H, 10.0 + outer), atol=1e-12)
        np.testing.assert_allclose(band.frame["p10"], (10.0 + outer, H, 10.0 + outer), atol=1e-12)
        np.testing.assert_allclose(band.frame["p01"], (8.0 - outer, H, 9.0 - outer), atol=1e-12)
        p = grid_spacing(width)
        assert band.resolution == (math.ceil((2 + 2 * outer) / p), math.ceil((1 + 2 * outer) / p))
    # Cells: exactly the grid cells whose centres lie in the band (an independent distance formula).
    for band, inner, outer in ((surrounding, 0.0, w), (background, w, g)):
        d = plan_distance(task, all_cells(band))
        expected = np.flatnonzero((d > inner) & (d <= outer))
        np.testing.assert_array_equal(band.cells, expected)
        np.testing.assert_allclose(band.points[:, 1], H)
        np.testing.assert_allclose(band.normals, np.tile((0.0, 1.0, 0.0), (band.point_count, 1)), atol=1e-12)
    assert_area(surrounding, (2 + 2 * w) * (1 + 2 * w) - 2 * 1, 2 * (3 + 3 + 4 * w))
    assert_area(background, (2 + 2 * g) * (1 + 2 * g) - (2 + 2 * w) * (1 + 2 * w), 2 * (3 + 2 * (3 + 4 * w) + 4 * g))
    assert surrounding.on_grid(np.ones(surrounding.point_count)).count() == surrounding.point_count


def test_a_band_on_its_grid_has_zeros_under_the_mask() -> None:
    """The cells a band lacks hold 0, not uninitialised memory: a NaN there made the plans' colour norm warn."""
    surrounding = derived(desk(room(), "desk", 8.0, 9.0).build()).surfaces[1]
    nu, nv = surrounding.resolution
    for _ in range(3):  # leave NaNs in freed memory of the grid's size, where an uninitialised grid would land
        np.full(nu * nv, np.nan)
        grid = surrounding.on_grid(np.ones(surrounding.point_count))
        assert grid.count() == surrounding.point_count
        np.testing.assert_array_equal(np.ma.getdata(grid)[grid.mask], 0.0)


def test_a_task_area_at_a_wall_has_its_bands_clipped_to_the_room() -> None:
    scene = derived(desk(room((6.0, 5.0)), "wall", 0.0, 3.0).build())
    task, surrounding, background = scene.surfaces
    np.testing.assert_allclose(surrounding.frame["p00"], (0.0, H, 3.5), atol=1e-12)  # stops at the wall x = 0
    np.testing.assert_allclose(background.frame["p00"], (0.0, H, 5.0), atol=1e-12)  # and at z = 5
    np.testing.assert_allclose(background.frame["p01"], (0.0, H, 0.0), atol=1e-12)  # 3.5 m would leave z = 0
    for band in (surrounding, background):
        xz = band.points[:, [0, 2]]
        assert np.all((xz >= 0) & (xz <= (6.0, 5.0)))
    w = SURROUNDING_WIDTH_M
    assert_area(surrounding, (2 + w) * (1 + 2 * w) - 2, 2 * (2 + 1 + 2 * w + 2 + w))
    # The background: the rest of the room within 3.5 m of the desk: x < 5.5, every z.
    assert_area(background, 5.5 * 5.0 - (2 + w) * (1 + 2 * w), 2 * (5.5 + 5.0 + 2 + w + 1 + 2 * w))


def test_two_task_areas_side_by_side_split_the_space_between_them_at_half_way() -> None:
    builder = desk(desk(room(), "a", 8.0, 10.0), "b", 10.6, 10.0)  # a gap of 0.6 m < 2 × 0.5 m
    scene = derived(builder.build())
    names = [s.name for s in scene.surfaces]
    assert names == ["kido_rect_workspace_a", "kido_rect_surrounding_a", "kido_rect_background_a",
                     "kido_rect_workspace_b", "kido_rect_surrounding_b", "kido_rect_background_b"]
    a, sa, ga, b, sb, gb = scene.surfaces
    assert sa.points[:, 0].max() < 10.3 < sb.points[:, 0].min()  # the gap's middle line
    for band in (sa, ga, sb, gb):  # no band reaches into either task area
        xz = band.points[:, [0, 2]]
        assert np.all(plan_distance(a, xz) > 0) and np.all(plan_distance(b, xz) > 0)
    for mine, own, theirs in ((sa, a, b), (sb, b, a), (ga, a, b), (gb, b, a)):
        xz = mine.points[:, [0, 2]]  # every point belongs to the nearer task area, never to the other's band
        assert np.all(plan_distance(own, xz) <= plan_distance(theirs, xz)), mine.name
    xz = ga.points[:, [0, 2]]  # the background leaves out both surroundings
    assert np.all(np.minimum(plan_distance(a, xz), plan_distance(b, xz)) > SURROUNDING_WIDTH_M)


def test_a_point_as_near_to_two_task_areas_belongs_to_the_first() -> None:
    from kido_warp.scene import surroundings

    scene = desk(desk(room(), "a", 8.0, 10.0), "b", 11.0, 10.0).build()  # 1 m apart: they tie on x = 10.5
    areas = [surroundings._task_area(s) for s in scene.surfaces]
    whole_room = (np.zeros(2), np.full(2, 20.0))
    tie = np.array([[10.5, 9.5], [10.5, 10.4]])  # beside both, and above the gap (d ties there, and the straight
    for index, expected in ((0, [True, True]), (1, [False, False])):  # distance too)
        assert list(surroundings._is_in_band(tie, areas, index, (0.0, 0.5), whole_room)) == expected
    # 0.7 m above the gap, off its middle: d ties (it is the height above both), the straight-line nearer one owns.
    off_middle = np.array([[10.4, 10.7], [10.6, 10.7]])
    assert [a.distance(off_middle[:1])[0] for a in areas] == pytest.approx([0.7, 0.7])
    assert list(surroundings._is_in_band(off_middle, areas, 0, (0.5, 3.5), whole_room)) == [True, False]
    assert list(surroundings._is_in_band(off_middle, areas, 1, (0.5, 3.5), whole_room)) == [False, True]


def test_a_rotated_task_area_gets_bands_in_its_own_frame() -> None:
    scene = derived(desk(room(), "r", 9.0, 10.0, angle_deg=30.0).build())
    task, surrounding, background = scene.surfaces
    u_task = np.subtract(task.frame["p10"], task.frame["p00"])
    u_band = np.subtract(surrounding.frame["p10"], surrounding.frame["p00"])
    np.testing.assert_allclose(np.cross(u_task, u_band), 0.0, atol=1e-12)  # the grid follows the task area's axes
    d = plan_distance(task, all_cells(surrounding))
    np.testing.assert_array_equal(surrounding.cells, np.flatnonzero((d > 0) & (d <= SURROUNDING_WIDTH_M)))
    w = SURROUNDING_WIDTH_M
    assert_area(surrounding, (2 + 2 * w) * (1 + 2 * w) - 2, 2 * (3 + 3 + 4 * w))
    np.testing.assert_allclose(surrounding.normals[:, 1], 1.0)


def test_a_task_area_filling_the_room_gets_no_band_and_a_warning() -> None:
    scene = desk(room((2.0, 1.0)), "all", 0.0, 1.0).build()
    with pytest.warns(KidoWarning) as caught:
        result = add_surroundings(scene)
    assert [s.name for s in result.surfaces] == ["kido_rect_workspace_all"]
    (message,) = [str(w.message) for w in caught]
    assert "'kido_rect_workspace_all': no surrounding area derived" in message and "\n" not in message


def test_a_small_room_may_leave_no_background_without_a_warning() -> None:
    scene = derived(desk(room((3.0, 2.0)), "a", 0.5, 1.5).build())  # the surrounding reaches every wall
    assert [s.type for s in scene.surfaces] == ["workspace", "surrounding"]


def test_the_room_is_the_cross_section_at_the_task_height() -> None:
    # A ground plane far larger than the room lies below the task height: it does not widen the room.
    builder = room((6.0, 5.0)).add_quad((-50, -0.1, 50), (50, -0.1, 50), (-50, -0.1, -50), 0.2,
                                          name="ground")
    scene = derived(desk(builder, "a", 2.0, 3.0).build())
    for band in scene.surfaces[1:]:
        xz = band.points[:, [0, 2]]
        assert np.all((xz >= 0) & (xz <= (6.0, 5.0))), band.name


def test_bands_leave_out_the_inside_of_furniture_but_not_the_room_shell() -> None:
    cupboard = ((10.0, 0.0, 12.0), (12.0, 1.9, 13.0))  # in the background, reaching above the task height
    plain = derived(desk(room(), "a", 8.0, 10.0).build())
    furnished = derived(desk(room().add_box(*cupboard, 0.5, name="cupboard"), "a", 8.0, 10.0).build())
    low, high = np.array(cupboard)[:, [0, 2]]
    for before, after in zip(plain.surfaces[1:], furnished.surfaces[1:], strict=True):
        inside = np.all((all_cells(before) > low) & (all_cells(before) < high), axis=1)
        np.testing.assert_array_equal(after.cells, np.setdiff1d(before.cells, np.flatnonzero(inside)))
    assert len(plain.surface("kido_rect_background_a").cells) > len(furnished.surface("kido_rect_background_a").cells)
    # A room modelled as one closed box, and a large node holding open space (a third of the room): not furniture.
    for big in (((0, 0, 0), (20, 3, 20)), ((0, 0, 0), (20, 3, 6.7))):
        shell = derived(desk(SceneBuilder(task="34.2").add_room((20.0, 3.0, 20.0), floor=0.2, walls=0.5,
                                                                ceiling=0.7).add_box(*big, 0.5, name="big"),
                             "a", 8.0, 10.0).build())
        for a, b in zip(plain.surfaces[1:], shell.surfaces[1:], strict=True):
            np.testing.assert_array_equal(a.cells, b.cells)


def test_scenes_that_name_their_bands_or_have_no_room_are_left_as_they_are() -> None:
    named = (desk(room(), "a", 8.0, 10.0)
             .add_rect_grid("kido_rect_surrounding_a", (7.5, H, 10.5), (10.5, H, 10.5), (7.5, H, 8.5), (6, 4))
             .build())
    assert [s.type for s in named.surfaces] == ["workspace", "surrounding"]
    assert derived(named) is named
    no_room = desk(SceneBuilder(task="34.2"), "a", 0.0, 1.0).build()
    assert derived(no_room) is no_room


def test_a_task_area_that_is_not_horizontal_gets_no_band() -> None:
    scene = room().add_rect_grid("kido_rect_workspace_board", (1, 1, 0.01), (3, 1, 0.01), (1, 2, 0.01),
                                 (4, 2)).build()
    with pytest.warns(KidoWarning, match="not horizontal"):
        assert add_surroundings(scene) is scene


def test_only_task_areas_with_a_task_get_bands_and_the_others_still_bound_them() -> None:
    untasked = SceneBuilder().add_room((20.0, 3.0, 20.0), floor=0.2, walls=0.5, ceiling=0.7)
    no_task = desk(untasked, "a", 8.0, 10.0).build()
    assert derived(no_task) is no_task
    mixed = derived(untasked.add_rect_grid("kido_rect_workspace_b", (10.6, H, 10.0), (12.6, H, 10.0),
                                           (10.6, H, 9.0), (4, 2), task="34.2").build())
    a, b = mixed.surfaces[0], mixed.surfaces[1]
    assert (a.task, b.task) == (None, "34.2")
    assert [s.name for s in mixed.surfaces] == ["kido_rect_workspace_a", "kido_rect_workspace_b",
                                               "kido_rect_surrounding_b", "kido_rect_background_b"]
    for band in mixed.surfaces[2:]:  # b's bands stay out of a, and split the gap with it
        assert np.all(plan_distance(a, band.points[:, [0, 2]]) > 0) and band.points[:, 0].min() > 10.3


def test_the_office_gets_two_bands_per_desk() -> None:
    loaded = load_scene(scene_path("office"))  # without the bands, whether or not the loader derives them
    office = replace(loaded, surfaces=[s for s in loaded.surfaces if s.type not in BAND_TYPES])
    scene = derived(office)
    desks = [s.id for s in office.surfaces if s.type == "workspace"]
    assert desks == ["desk1", "desk2", "desk3", "desk4"]
    names = [s.name for s in scene.surfaces]
    for ident in desks:
        at = names.index(f"kido_rect_workspace_{ident}")
        assert names[at + 1: at + 3] == [f"kido_rect_surrounding_{ident}", f"kido_rect_background_{ident}"]
    bands = [s for s in scene.surfaces if s.cells is not None]
    assert len(bands) == 8 and len(scene.surfaces) == len(office.surfaces) + 8
    for band in bands:
        assert band.task == "34.2" and band.point_count > 0 and np.all(np.diff(band.cells) > 0)
        np.testing.assert_allclose(band.points[:, 1], 0.76, atol=1e-6)
    # Desks 1 and 3 are 0.6 m apart: their surroundings meet half way, at z = −2.3 m.
    assert scene.surface("kido_rect_surrounding_desk1").points[:, 2].min() > -2.3
    assert scene.surface("kido_rect_surrounding_desk3").points[:, 2].max() < -2.3
    assert scene.point_count == office.point_count + sum(b.point_count for b in bands)
