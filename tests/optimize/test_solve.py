"""``optimise`` end to end on small rooms: every solver, every kind of variable, multi-start, spacing, the fresh
verification, and failure modes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from optimize_scenes import MOUNTING_HEIGHT, convex_room

from kido_warp.errors import KidoError
from kido_warp.evaluation.requirements import Requirement
from kido_warp.optimize import solve
from kido_warp.optimize.objective import DEFAULT_MARGIN
from kido_warp.optimize.params import Layout, LayoutSpace, Limits
from kido_warp.optimize.solve import coarsened, optimise, start_layouts
from kido_warp.optimize.verify import verify_layout
from kido_warp.scene.builder import SceneBuilder
from kido_warp.scene.surfaces import cyl_points, rect_points

REACHABLE = {"R": Requirement("R", "reachable", E_m_r=120.0, E_m_m=300.0, U_o=0.3, E_z=0.0, E_m_wall=0.0,
                              E_m_ceiling=0.0)}
"""Met by the two spots spread over the work plane, missed with both in one corner (checked below)."""
FAST = {"samples": 8, "bounces": 2, "resolution": (6, 6), "requirements": REACHABLE, "device": "cpu"}
"""Small grids, few steps; 8 recorded paths (the default): fewer let the optimiser fit their noise, and the
verification (fresh paths) then finds the task missed."""


def cornered(kind: str = "photometric"):
    """Two luminaires with a broad (cosine) distribution aimed straight down, both in the room's corner."""
    return convex_room(kind, task="R", positions=[(0.4, MOUNTING_HEIGHT, 0.4), (1.0, MOUNTING_HEIGHT, 0.4)],
                       tilted=False)


@pytest.mark.parametrize("solver", ["bfgs", "lm", "ncg"])
def test_every_solver_spreads_the_cornered_spots_until_the_task_is_met(solver):
    solution = optimise(cornered(), vary=("position",), solver=solver, starts=1, max_steps=60, throw=False, **FAST)
    assert solution.starts[0].label == "scene"
    assert solution.history[-1] < 0.01 * solution.history[0]
    v = solution.verification
    assert v.workspace_verdict == "pass", [(s.metrics.E_avg, s.metrics.U_o) for s in v.evaluation.surfaces]
    np.testing.assert_array_equal(solution.layout.position[:, 1], MOUNTING_HEIGHT)
    assert v.result.seed == 0  # kido simulate --seed 0's run (the paths use other seeds)


def test_the_corner_start_fails_before():
    v = verify_layout(cornered(), requirements=REACHABLE, samples=64, bounces=2)
    assert v.workspace_verdict == "fail"


def test_dimming_with_the_energy_term_dims_down_but_stays_compliant():
    spread = convex_room("spot", task="R", positions=[(1.4, MOUNTING_HEIGHT, 2.0), (2.6, MOUNTING_HEIGHT, 2.0)],
                         tilted=False)
    solution = optimise(spread, vary=("dimming",), starts=1, max_steps=80, throw=False, **FAST)
    assert np.all(solution.layout.dimming < 0.9)  # full output was far more than needed
    assert solution.verification.workspace_verdict == "pass"


def test_rotation_turns_spots_back_onto_the_work_plane_within_the_tilt_limit():
    scene = convex_room("spot", task="R")
    limits = Limits(max_tilt_deg=40.0)
    space = LayoutSpace(scene, ("rotation",), limits)
    away = space.layout(np.array([1.5, 0.0, 0.0, -1.5, 0.0, 0.0]))  # both tilted about 36° off their aim
    solution = optimise(away.applied_to(scene), vary=("rotation",), limits=limits, starts=1, max_steps=60,
                        throw=False, **FAST)
    assert solution.history[-1] < 0.5 * solution.history[0]
    for q0, q in zip(away.rotation, solution.layout.rotation, strict=True):
        axis0, axis = (-_matrix(x)[:, 2] for x in (q0, q))
        assert np.degrees(np.arccos(np.clip(axis0 @ axis, -1, 1))) < 40.0


def _matrix(q):
    from kido_warp.scene.model import quat_to_matrix

    return quat_to_matrix(q)


@pytest.mark.parametrize("batch", [False, True])
def test_multi_start_order_and_early_stop(batch: bool):
    scene = cornered()
    space = LayoutSpace(scene, ("position",))
    labels = [label for label, _ in start_layouts(space, 4, seed=0)]
    assert labels == ["scene", "grid", "random 1", "random 2"]
    solution = optimise(scene, vary=("position",), starts=4, max_steps=60, throw=False, verify=False,
                        batch_starts=batch, **FAST)
    # a start that meets every target (J = 0) ends the search: later starts are not run; batched, the regular
    # grid meets them at once, and every other start stops before its first step
    assert [s.label for s in solution.starts][:1] == ["scene"]
    assert solution.value == min(s.loss for s in solution.starts) == 0.0
    if batch:
        assert [s.result for s in solution.starts] == ["stopped", "successful", "stopped", "stopped"]
        assert all(s.steps == 0 for s in solution.starts)
    else:
        assert solution.starts[-1].loss == 0.0 and len(solution.starts) <= 2


UNREACHABLE = {"R": Requirement("R", "unreachable", E_m_r=200.0, E_m_m=300.0, U_o=0.7, E_z=0.0, E_m_wall=0.0,
                                 E_m_ceiling=0.0)}
"""Beyond the two spots (U_o 0.7): no start reaches J = 0, so every start runs to its end."""


def test_batched_starts_follow_the_one_by_one_paths():
    """Three starts in lockstep (one vmapped BFGS step, one host call for all) take each start's own path: the
    same steps, θ and objective history as one start after another, to float32 rounding; progress comes per start,
    in order. The vmapped step takes every start's gradient at every step (optimistix's accept/reject ``cond``
    becomes a select): more backward passes, as documented."""
    runs = {}
    for batch in (False, True):
        seen = []
        runs[batch] = optimise(cornered(), vary=("position",), starts=3, max_steps=20, throw=False, verify=False,
                               batch_starts=batch, progress=lambda p, seen=seen: seen.append((p.start, p.step)),
                               **{**FAST, "requirements": UNREACHABLE})
        assert [start for start, _ in seen] == sorted(start for start, _ in seen)
        assert [step for start, step in seen if start == 1] == list(range(runs[batch].starts[1].steps + 1))
    one, batched = runs[False], runs[True]
    assert [s.label for s in batched.starts] == [s.label for s in one.starts] == ["scene", "grid", "random 1"]
    for a, b in zip(one.starts, batched.starts, strict=True):
        assert a.steps == b.steps
        np.testing.assert_allclose(b.theta, a.theta, atol=1e-4)
        np.testing.assert_allclose(b.history, a.history, rtol=1e-4)
    assert batched.value == min(s.loss for s in batched.starts)
    assert batched.stats["backward_passes"] > one.stats["backward_passes"]


def test_a_start_whose_objective_stopped_falling_ends_stalled(monkeypatch):
    """A start ends at the first step after which J fell by less than STALL_GAIN over STALL_STEPS steps, and it
    counts as converged (``throw`` does not raise)."""
    from kido_warp.optimize import solve

    monkeypatch.setattr(solve, "STALL_STEPS", 3)
    monkeypatch.setattr(solve, "STALL_GAIN", 0.02)
    solution = optimise(cornered(), vary=("position",), starts=1, max_steps=60, verify=False,
                        **{**FAST, "requirements": UNREACHABLE})
    start, h = solution.starts[0], solution.starts[0].history
    gains = [(h[k - 3] - h[k]) / h[k - 3] for k in range(3, len(h))]
    assert start.result == "stalled" and 3 < start.steps == len(h) - 1 < 60
    assert gains[-1] < 0.02 <= min(gains[:-1])


def test_a_start_far_behind_an_ended_one_is_abandoned(monkeypatch):
    """One by one, a start whose J after ABANDON_AFTER_STEPS steps is above ABANDON_FACTOR times the least J an
    earlier start ended with stops there ("abandoned"); the others run to their end, and none is abandoned
    without the rule."""
    from kido_warp.optimize import solve

    def run():
        return optimise(cornered(), vary=("position",), starts=4, max_steps=12, throw=False, verify=False,
                        batch_starts=False, **{**FAST, "requirements": UNREACHABLE})

    monkeypatch.setattr(solve, "ABANDON_AFTER_STEPS", 3)
    monkeypatch.setattr(solve, "ABANDON_FACTOR", 1.0)
    starts = run().starts
    expected, best = [], starts[0].loss
    for s in starts[1:]:
        expected.append(s.history[3] > best)
        if not expected[-1]:
            best = min(best, s.loss)
    assert starts[0].result != "abandoned" and starts[0].steps > 3
    assert [s.result == "abandoned" for s in starts[1:]] == expected and any(expected)
    assert all(s.steps == 3 for s in starts[1:] if s.result == "abandoned")
    monkeypatch.setattr(solve, "ABANDON_FACTOR", float("inf"))
    assert not [s for s in run().starts if s.result == "abandoned"]


def _walls(limit: float) -> dict[str, Requirement]:
    return {"R": dataclasses.replace(REACHABLE["R"], E_m_wall=limit)}


def _missed_first(monkeypatch, quantities=("E_m_wall",)) -> list[str]:
    """Make the first verification find every check passing but those of ``quantities`` (the later ones as
    simulated); the room's verdict of every call."""
    verdicts: list[str] = []

    def verify(*args, **kwargs):
        v = verify_layout(*args, **kwargs)
        if not verdicts:
            for s in v.evaluation.surfaces:
                s.checks = [dataclasses.replace(c, verdict="fail" if c.quantity in quantities else "pass")
                            if c.verdict is not None else c for c in s.checks]
        verdicts.append(v.verdict)
        return v

    monkeypatch.setattr(solve, "verify_layout", verify)
    return verdicts


@pytest.mark.parametrize("whole_room", [True, False])
def test_a_room_check_missed_where_the_estimate_meets_it_gets_another_round(monkeypatch, whole_room: bool):
    """A wall that the fresh simulation finds short while the optimiser's estimate meets it (its noise) is worked
    on in another round with a wider margin: the room decides (``whole_room=False``: the task areas alone, which
    pass)."""
    verdicts = _missed_first(monkeypatch)
    room = {} if whole_room else {"whole_room": False}  # the room is the default
    solution = optimise(cornered(), vary=("position",), starts=1, max_steps=60, throw=False, **room,
                        **{**FAST, "requirements": _walls(1.0)})
    assert verdicts[0] == "fail"
    if whole_room:
        assert solution.stats["rounds"] == len(verdicts) >= 2 and solution.stats["margin"] >= 2 * DEFAULT_MARGIN
    else:
        assert solution.stats["rounds"] == len(verdicts) == 1


def test_a_room_check_beyond_the_optimiser_ends_the_rounds(monkeypatch):
    """A wall target that positions alone cannot reach (the estimate misses it by far more than the margin) is
    not chased with wider margins: one round, and the miss is named."""
    verdicts = _missed_first(monkeypatch)
    solution = optimise(cornered(), vary=("position",), starts=1, max_steps=60, throw=False,
                        **{**FAST, "requirements": _walls(5000.0)})
    assert verdicts == ["fail"] and solution.stats["rounds"] == 1
    assert solution.stats["miss"].startswith("kido_rect_wall_x0: ")


@pytest.mark.parametrize("whole_room", [True, False])
def test_a_miss_beyond_the_optimiser_beside_one_within_it(monkeypatch, whole_room: bool):
    """The task area's Ē missed where the estimate meets it, and a wall beyond reach: the room cannot pass, so
    no further round; the task areas alone can, so they get one."""
    verdicts = _missed_first(monkeypatch, ("E_m_wall", "E_m_r"))
    solution = optimise(cornered(), vary=("position",), starts=1, max_steps=60, throw=False, whole_room=whole_room,
                        **{**FAST, "requirements": _walls(5000.0)})
    assert verdicts[0] == "fail" and solution.stats["rounds"] == len(verdicts)
    assert (len(verdicts) == 1) if whole_room else (len(verdicts) >= 2)


def test_least_squares_starts_run_one_by_one_even_when_batched():
    """LM's reverse-mode Jacobian would nest a vmap inside the starts' vmap: its starts run one after another."""
    solution = optimise(cornered(), vary=("position",), solver="lm", starts=2, max_steps=5, throw=False,
                        verify=False, batch_starts=True, **{**FAST, "requirements": UNREACHABLE})
    assert [s.steps for s in solution.starts] == [5, 5]
    assert solution.stats["backward_passes"] > 0


def test_the_final_layout_keeps_the_spacing_exactly():
    scene = convex_room("spot", task="R", positions=[(2.0, MOUNTING_HEIGHT, 2.0)] * 2)
    solution = optimise(scene, vary=("position",), limits=Limits(min_spacing_m=1.5), starts=1, max_steps=30,
                        throw=False, verify=False, **FAST)
    space = solution.problem.space
    assert np.all(space.spacing(solution.starts[0].initial) >= 1.5)  # the start is projected
    assert np.all(space.spacing(solution.layout) >= 1.5)


def test_throw_raises_when_not_converged():
    with pytest.raises(RuntimeError, match="did not converge"):
        optimise(cornered(), vary=("position",), starts=1, max_steps=1, verify=False, **FAST)


def test_nan_illuminance_is_an_error(monkeypatch):
    from kido_warp.optimize.warp_grad import IlluminanceModel

    monkeypatch.setattr(IlluminanceModel, "forward", lambda self, *a: np.full(self.point_count, np.nan))
    with pytest.raises(KidoError, match="objective is not finite at the start"):
        optimise(cornered(), starts=1, max_steps=5, verify=False, **FAST)


def test_bad_arguments():
    with pytest.raises(KidoError, match="unknown solver"):
        optimise(cornered(), solver="adam", verify=False, **FAST)
    with pytest.raises(KidoError, match="max_steps"):
        optimise(cornered(), max_steps=0, verify=False, **FAST)


def test_coarsened_grids_follow_the_placement_rule():
    scene = convex_room("spot", grid=12)
    builder_scene = SceneBuilder().add_cyl_grid("kido_cyl_activity_person", (2.0, 1.0, 2.0), 0.4, 0.3, (12, 4)).build()
    scene.surfaces = scene.surfaces + builder_scene.surfaces
    coarse = coarsened(scene, (5, 20))
    plane, wall, cylinder = coarse.surfaces
    assert plane.resolution == (5, 12) and wall.resolution == (4, 3) and cylinder.resolution == (5, 4)
    f = plane.frame
    points, normals = rect_points(f["p00"], f["p10"], f["p01"], 5, 12)
    np.testing.assert_allclose(plane.points, points)
    f = cylinder.frame
    points, normals = cyl_points(f["top"], f["bottom"], f["radius"], f["axis_x"], f["axis_z"], 5, 4)
    np.testing.assert_allclose(cylinder.points, points)
    np.testing.assert_allclose(cylinder.normals, normals)
    assert coarsened(scene, None) is scene
    assert Layout.of(coarse).position.shape == (2, 3)
    # surfaces whose objective terms are all averages (wall, cylinder) take the average cap too; the work plane
    # (a uniformity term) does not
    coarse = coarsened(scene, (10, 10), (2, 3))
    assert [s.resolution for s in coarse.surfaces] == [(10, 10), (2, 3), (2, 3)]
    assert [s.resolution for s in coarsened(scene, None, (2, 3)).surfaces] == [(12, 12), (2, 3), (2, 3)]


def test_a_mean_over_the_average_grid_is_the_fine_grids_within_a_per_cent():
    """AVERAGE_RESOLUTION's claim on the office: the walls', ceiling's and cylinders' means from its points are
    those of 64 × 64 points within 1.1 % (direct light, the same luminaires; 8 × 8 would miss by 5 %)."""
    from kido_warp.optimize.solve import AVERAGE_RESOLUTION, OPTIMISER_RESOLUTION
    from kido_warp.optimize.warp_grad import IlluminanceModel
    from kido_warp.scene.gltf import load_scene
    from kido_warp.scenes import scene_path

    office = load_scene(scene_path("office"))
    means = []
    for resolution, average in (((64, 64), None), (OPTIMISER_RESOLUTION, AVERAGE_RESOLUTION)):
        scene = coarsened(office, resolution, average)
        E = IlluminanceModel(scene, bounces=0, device="cpu").forward(*vars(Layout.of(scene)).values())
        offsets = scene.surface_offsets()
        means.append([E[offsets[k]:offsets[k + 1]].mean() for k in range(len(scene.surfaces))])
    assert [s.resolution for s in scene.surfaces if s.type != "workspace" and s.cells is None] == (
        [AVERAGE_RESOLUTION] * 9)
    assert all(s is o for s, o in zip(scene.surfaces, office.surfaces, strict=True) if o.cells is not None)  # bands
    np.testing.assert_allclose(means[1], means[0], rtol=0.011)


def test_public_names_load_lazily():
    import subprocess
    import sys

    code = ("import sys, kido_warp.optimize as o; cheap = 'warp' not in sys.modules; "
            "print(cheap, o.optimise.__module__, sorted(o.__all__) == o.__all__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["True", "kido_warp.optimize.solve", "True"]
