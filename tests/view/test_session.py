"""The planning session driven as the browser drives it: edits while the simulation runs, against fresh simulations.

The invariant behind "no stale samples": every published state equals a fresh ``Simulation`` of that state's
layout (same seed and bounces) after as many samples: exactly (float64 rounding) for simulated states, to
float32 rounding for the cached-path first update after an edit.
"""

from __future__ import annotations

import threading
import time
from dataclasses import replace

import numpy as np
import pytest
from conftest import needs_cuda
from numpy.testing import assert_allclose
from viewtools import BOUNCES, office

from kido_warp.errors import KidoError
from kido_warp.evaluation.evaluation import evaluate
from kido_warp.evaluation.requirements import builtin_requirements
from kido_warp.scene.gltf import load_scene
from kido_warp.simulation import Simulation
from kido_warp.view import relight
from kido_warp.view.session import CACHE_SAMPLES, Session, ViewState

MAX_SAMPLES = 20
"""Samples per point at which the test sessions rest."""
SEED = 7
WAIT_S = 60.0
"""Longest wait for a state (kernels may compile on a cold cache)."""
SAME_RTOL = 1e-12
"""Simulated states against a fresh simulation: the same float32 samples, float64 sums added in other batches."""
CACHED_RTOL = 2e-5
"""Cached-path states: the same paths evaluated per luminaire, float32 sums in another order (relative to max)."""
CACHED_STDERR_RTOL = 2e-4
"""Their standard errors: differences of squared sums, less exact."""
MOVE = {"position": [1.6, 2.5, -3.6], "rotation": [-0.62, 0.0, 0.2, 0.76]}
"""A move of luminaire 0 over the back desks, tilted."""
OFFICE = office()
"""The office at the tests' grid."""


def _close(a: np.ndarray, b: np.ndarray, rtol: float) -> bool:
    return bool(np.max(np.abs(a - b)) <= rtol * np.max(np.abs(b)))


def fresh(scene, *, bounces: int = BOUNCES, moves: dict[int, dict] | None = None, device: str = "cpu") -> Simulation:
    """A new simulation of ``scene`` with luminaire edits applied (the reference of every comparison)."""
    simulation = Simulation(scene, bounces=bounces, device=device, seed=SEED)
    for index, change in (moves or {}).items():
        simulation.set_luminaire(index, **change)
    return simulation


def assert_matches(state: ViewState, simulation: Simulation) -> None:
    """``state`` holds exactly what ``simulation`` gives after as many samples (it is run up to them)."""
    reference = simulation.run(samples=state.samples)
    assert reference.samples == state.samples
    if state.cached:
        assert _close(state.result.E_lux, reference.E_lux, CACHED_RTOL)
        assert _close(state.result.stderr_lux, reference.stderr_lux, CACHED_STDERR_RTOL)
        assert _close(state.result.surface_stderr_lux, reference.surface_stderr_lux, CACHED_STDERR_RTOL)
    else:
        assert_allclose(state.result.E_lux, reference.E_lux, rtol=SAME_RTOL)
        assert_allclose(state.result.stderr_lux, reference.stderr_lux, rtol=SAME_RTOL, atol=1e-12)
        assert_allclose(state.result.surface_stderr_lux, reference.surface_stderr_lux, rtol=SAME_RTOL, atol=1e-12)
    assert_allclose(state.result.E_direct_lux, reference.E_direct_lux, rtol=CACHED_RTOL)


@pytest.fixture
def session():
    s = Session(OFFICE, bounces=BOUNCES, device="cpu", seed=SEED, max_samples=MAX_SAMPLES).start()
    yield s
    s.stop()


def converged(s: Session, layout: int) -> ViewState:
    return s.wait(lambda st: st.layout == layout and st.status == "converged", WAIT_S)


def test_first_state_is_cached_then_refines_to_a_fresh_simulation(session) -> None:
    first = session.wait(lambda st: st.result is not None, WAIT_S)
    assert first.cached and first.samples == CACHE_SAMPLES and first.layout == 0
    reference = fresh(OFFICE)
    assert_matches(first, reference)
    last = converged(session, 0)
    assert not last.cached and last.samples == MAX_SAMPLES and last.error is None
    assert_matches(last, reference)
    assert last.evaluation.verdict == evaluate(OFFICE, reference.result()).verdict == "fail"


def test_a_move_relights_only_that_luminaire_and_no_stale_sample_is_counted(session, monkeypatch) -> None:
    before = converged(session, 0)
    relit: list[int] = []
    original = relight.Relighter.relight
    monkeypatch.setattr(relight.Relighter, "relight", lambda self, i, **kw: (relit.append(i), original(self, i, **kw)))
    session.set_paused(True)  # the first update alone, deterministically
    layout = session.move_luminaire(0, **MOVE)
    first = session.wait(lambda st: st.layout == layout, WAIT_S)
    assert relit == [0]
    assert first.cached and first.samples == CACHE_SAMPLES
    reference = fresh(OFFICE, moves={0: MOVE})
    assert_matches(first, reference)
    states: list[ViewState] = []
    recording = threading.Thread(target=_record, args=(session, first.version, states), daemon=True)
    recording.start()
    session.set_paused(False)
    recording.join(WAIT_S)
    assert states[-1].status == "converged" and {st.layout for st in states} == {layout}
    for state in sorted({st.samples: st for st in states}.values(), key=lambda st: st.samples):
        assert_matches(state, reference)  # every state of the new layout holds its samples only
    final = states[-1]
    assert np.allclose(final.poses[0].position, MOVE["position"])
    desk = final.evaluation.surface("kido_rect_workspace_desk3").metrics.E_avg
    assert abs(desk - before.evaluation.surface("kido_rect_workspace_desk3").metrics.E_avg) > 0.05 * desk


@pytest.mark.cuda
@needs_cuda
def test_on_cuda_every_state_is_a_fresh_simulation() -> None:
    with Session(OFFICE, bounces=BOUNCES, device="cuda", seed=SEED, max_samples=MAX_SAMPLES) as s:
        assert_matches(s.wait(lambda st: st.result is not None, WAIT_S), fresh(OFFICE, device="cuda"))
        s.set_paused(True)
        layout = s.move_luminaire(0, **MOVE)
        reference = fresh(OFFICE, moves={0: MOVE}, device="cuda")
        assert_matches(s.wait(lambda st: st.layout == layout, WAIT_S), reference)
        s.set_paused(False)
        assert_matches(converged(s, layout), reference)


def _record(s: Session, version: int, into: list[ViewState]) -> None:
    """Collect every state published after ``version`` until the session converges on a moved layout."""
    while True:
        state = s.wait_newer(version, WAIT_S)
        into.append(state)
        version = state.version
        if state.status == "converged":
            return


def test_rapid_moves_end_in_the_last_layout(session) -> None:
    session.wait(lambda st: st.result is not None, WAIT_S)
    for k in range(6):
        layout = session.move_luminaire(2, position=[4.6 - 0.2 * k, 2.8, -1.6 - 0.3 * k])
        time.sleep(0.01)
    final = converged(session, layout)
    assert final.poses[2].position == pytest.approx((3.6, 2.8, -3.1))
    assert_matches(final, fresh(OFFICE, moves={2: {"position": [3.6, 2.8, -3.1]}}))


def test_requirement_edits_re_evaluate_without_simulating(session) -> None:
    state = converged(session, 0)
    session.set_requirement("E_m_r", 50.0)
    edited = session.state()
    assert edited.result is state.result and edited.version > state.version
    table = builtin_requirements()
    table["34.2"] = replace(table["34.2"], E_m_r=50.0)
    expected = evaluate(OFFICE, state.result, table)
    assert [s.verdict for s in edited.evaluation.surfaces] == [s.verdict for s in expected.surfaces]
    desks = [s for s in edited.evaluation.surfaces if s.surface.type == "workspace"]
    assert [c.verdict for s in desks for c in s.checks if c.quantity == "E_m_r"] == ["pass"] * 4
    assert [s.verdict for s in state.evaluation.surfaces if s.surface.type == "workspace"] != ["pass"] * 4
    with pytest.raises(KidoError, match="E_m_r ≤ E_m_m"):
        session.set_requirement("E_m_r", 5000.0)
    assert session.state().version == edited.version
    session.set_task("9.1")
    assert session.state().evaluation.surfaces[0].requirement.ref == "9.1"
    session.set_task("34.2")
    session.reset_requirements()
    assert session.active_requirement() == builtin_requirements()["34.2"]
    assert session.state().result is state.result


def test_reflectance_edit_restarts_the_indirect_part_only(session, monkeypatch) -> None:
    state = converged(session, 0)
    calls: list[tuple[int, bool]] = []
    original = relight.Relighter.relight
    monkeypatch.setattr(relight.Relighter, "relight", lambda self, i, direct=True: (calls.append((i, direct)),
                                                                                    original(self, i, direct=direct)))
    layout = session.set_reflectance("room_ceiling", [0.1, 0.1, 0.1])
    first = session.wait(lambda st: st.layout == layout, WAIT_S)
    assert first.cached and first.samples == CACHE_SAMPLES
    assert calls == [(0, False), (1, False), (2, False)]  # the direct terms are kept: paths only
    dark = load_scene(OFFICE.source, resolution_override=(8, 8))
    dark.reflectance[[i for i, n in enumerate(dark.triangle_node) if n == "room_ceiling"]] = 0.1
    assert_matches(first, fresh(dark))
    assert first.evaluation.surface("kido_rect_ceiling_main").metrics.E_avg < (
        state.evaluation.surface("kido_rect_ceiling_main").metrics.E_avg)
    assert session.reflectance("room_ceiling") == (0.1, 0.1, 0.1)


def test_dimming_and_bounces(session) -> None:
    session.wait(lambda st: st.result is not None, WAIT_S)
    session.set_dimming(1, 0.0)
    layout = session.set_bounces(2)
    state = converged(session, layout)
    assert state.result.bounces == 2
    assert_matches(state, fresh(OFFICE, bounces=2, moves={1: {"dimming": 0.0}}))


def test_pause_stops_sampling_and_edits_still_show(session) -> None:
    session.wait(lambda st: st.result is not None, WAIT_S)
    session.set_paused(True)
    paused = session.wait(lambda st: st.status == "paused", WAIT_S)
    time.sleep(0.3)
    assert session.state().samples == paused.samples
    layout = session.set_dimming(0, 0.5)
    moved = session.wait(lambda st: st.layout == layout, WAIT_S)
    assert moved.cached and moved.status == "paused"
    session.set_paused(False)
    assert converged(session, layout).samples == MAX_SAMPLES


@pytest.mark.parametrize("edit, message", [
    (lambda s: s.move_luminaire(3, position=[0, 0, 0]), "no luminaire 3"),
    (lambda s: s.move_luminaire(0, position=[0, float("nan"), 0]), "position must be finite"),
    (lambda s: s.move_luminaire(0, rotation=[0, 0, 0, 0]), "non-zero quaternion"),
    (lambda s: s.move_luminaire(0, position=[1, 2]), "position must be 3 numbers"),
    (lambda s: s.set_dimming(0, 1.5), "dimming must lie within 0..1"),
    (lambda s: s.set_reflectance("sofa", [0.5, 0.5, 0.5]), "no geometry node 'sofa'"),
    (lambda s: s.set_reflectance("room_floor", [0.5, 1.2, 0.5]), "reflectance must lie within 0..1"),
    (lambda s: s.set_bounces(-1), "bounces must be an integer ≥ 0"),
    (lambda s: s.set_requirement("E_x", 1.0), "unknown requirement field"),
    (lambda s: s.set_requirement("U_o", 1.5), "U_o must lie in"),
    (lambda s: s.set_task("99.9"), "unknown EN 12464-1 task reference"),
])
def test_bad_edits_are_refused(edit, message) -> None:
    s = Session(OFFICE, bounces=BOUNCES, device="cpu")  # not started: refusals need no worker
    with pytest.raises(KidoError, match=message):
        edit(s)
    assert s.state().layout == 0 and s.scene.luminaires[0].position.tolist() == OFFICE.luminaires[0].position.tolist()


def test_bad_sessions_are_refused() -> None:
    with pytest.raises(KidoError, match="unknown EN 12464-1 task reference"):
        Session(OFFICE, bounces=BOUNCES, device="cpu", task="99.9")
    with pytest.raises(KidoError, match="no luminaires"):
        Session(replace(OFFICE, luminaires=[]), bounces=BOUNCES, device="cpu")
    with pytest.raises(KidoError, match="unknown device"):
        Session(OFFICE, bounces=BOUNCES, device="tpu")


def test_stop_ends_the_worker_and_export_writes_the_layout(tmp_path) -> None:
    before = set(threading.enumerate())  # other tests' viewer threads in this process may still be ending
    s = Session(OFFICE, bounces=BOUNCES, device="cpu", max_samples=MAX_SAMPLES).start()
    s.wait(lambda st: st.result is not None, WAIT_S)
    s.move_luminaire(1, position=[2.5, 2.7, -2.0])
    s.set_dimming(1, 0.6)
    s.stop()
    assert not s.running
    assert not [t for t in set(threading.enumerate()) - before if t.name.startswith("kido-view")]
    written = load_scene(s.export_gltf(tmp_path / "new" / "layout.gltf"))
    assert written.luminaires[1].position.tolist() == pytest.approx([2.5, 2.7, -2.0])
    assert written.luminaires[1].dimming == pytest.approx(0.6)
    assert OFFICE.luminaires[1].position.tolist() == pytest.approx([3.0, 2.8, -1.6])  # the caller's scene untouched


def test_direct_light_only_is_converged_at_once() -> None:
    with Session(OFFICE, bounces=0, device="cpu", seed=SEED) as s:
        state = s.wait(lambda st: st.result is not None, WAIT_S)
        assert state.status == "converged" and state.samples == 0 and np.all(state.result.stderr_lux == 0)
        assert_allclose(state.result.E_lux, fresh(OFFICE, bounces=0).run().E_lux, rtol=CACHED_RTOL)
        layout = s.move_luminaire(1, position=[3.0, 2.8, -3.0])
        moved = s.wait(lambda st: st.layout == layout, WAIT_S)
        assert moved.status == "converged"
        assert_allclose(moved.result.E_lux, fresh(OFFICE, bounces=0, moves={1: {"position": [3.0, 2.8, -3.0]}}).run(
        ).E_lux, rtol=CACHED_RTOL)


def test_ugr_per_observer_follows_the_layout_and_the_task(session) -> None:
    """Every layout gets the UGRs of a fresh simulate_glare of it (same seed and bounces); a task change judges
    them again without simulating."""
    from kido_warp.glare import simulate_glare

    first = session.wait(lambda st: st.glare_layout == 0, WAIT_S)
    expected = simulate_glare(OFFICE, device="cpu", seed=SEED, bounces=BOUNCES)
    assert [(g.observer.name, g.UGR, g.verdict) for g in first.glare] == \
        [(g.observer.name, g.UGR, g.verdict) for g in expected]
    assert len(first.glare) == 4 and {g.UGR_L for g in first.glare} == {19.0}
    layout = session.move_luminaire(0, **MOVE)
    moved = session.wait(lambda st: st.glare_layout == layout, WAIT_S)
    assert [g.UGR for g in moved.glare] == [g.UGR for g in simulate_glare(session.scene, device="cpu", seed=SEED,
                                                                           bounces=BOUNCES)]
    assert [g.UGR for g in moved.glare] != [g.UGR for g in first.glare]
    session.set_task("10.4")  # UGR_L 25
    judged = session.state()
    assert [g.UGR for g in judged.glare] == [g.UGR for g in moved.glare] and {g.UGR_L for g in judged.glare} == {25.0}
    session.set_task("9.1")  # no UGR limit: no verdict
    assert {(g.UGR_L, g.verdict) for g in session.state().glare} == {(None, None)}
