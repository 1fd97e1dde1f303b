"""``optimise``: luminaire layouts that meet a task's EN 12464-1 targets, found by optimistix from several
starts, and judged by a fresh simulation.

The API follows optimistix: a pure residual function r(θ) (``LayoutProblem``), a solver object, and a returned
:class:`Solution` (value, result, stats); ``max_steps`` and ``throw`` are keyword-only. Each start runs the
solver to convergence on a coarse grid with a fixed set of recorded paths; the lowest objective wins, its
layout is projected onto the spacing constraint exactly, and ``verify`` simulates it afresh (new seed, the
scene's own grid, many samples). The optimiser's own estimate never decides a verdict.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kido_warp.defaults import DEFAULT_BOUNCES, DEFAULT_DEVICE, DEFAULT_RECORDED_PATHS
from kido_warp.errors import KidoError
from kido_warp.evaluation.checks import AVERAGE, rules_for
from kido_warp.evaluation.requirements import Requirement
from kido_warp.optimize.jax_bridge import jax_function
from kido_warp.optimize.objective import DEFAULT_MARGIN, Objective, Term, Weights
from kido_warp.optimize.params import Layout, LayoutSpace, Limits
from kido_warp.optimize.problem import LayoutProblem, StackedProblems
from kido_warp.optimize.verify import PATHS_SEED_OFFSET, Verification, verify_layout
from kido_warp.optimize.warp_grad import IlluminanceModel
from kido_warp.scene.kinds import kind_of, opening
from kido_warp.scene.model import Scene
from kido_warp.scene.surfaces import cyl_points, rect_points

OBJECTIVES = ("compliance", "power")
"""What ``optimise`` minimises: "compliance" (the targets' shortfalls) or "power" (the installed power in use,
Σ W·dimming, subject to the targets: dimming always varies)."""
SOLVERS = ("bfgs", "lm", "ncg")
"""Solver names: optimistix BFGS (on J), LevenbergMarquardt (on r, reverse-mode Jacobian), NonlinearCG (on J)."""
RTOL = 1e-3
"""Relative tolerance of the solvers' Cauchy termination (changes of θ and J between accepted steps): the
objective is float32 arithmetic (docs/design.md, Warp: JAX)."""
ATOL = 1e-7
"""Absolute tolerance of the same: J is a sum of squared relative shortfalls (the solvers see it divided by
its start value), 5e-5 for a 1 % shortfall, so the 1e-3 that suits J of order 1 stops a solver far from
compliance (it did, at J = 0.0135 in the office with six luminaires: after a few backtracking halvings the
accepted step changed J by less than 1e-3)."""
VERIFIED_ROUNDS = 3
"""Most optimisation rounds when verifying: a round whose layout the fresh simulation finds short of the room's
targets is followed by one from that layout on newly recorded paths, with twice the margin, while that can
close every miss (:func:`widening_helps`)."""
MARGIN_STEP = 0.05
"""The margin a round after a zero-margin one asks for."""
MAX_MARGIN = 0.4
"""The largest margin the rounds go to."""
OPTIMISER_RESOLUTION = (16, 16)
"""Largest grid per measuring surface while optimising (finer than the EN 12464-1 grid rule for rooms of
offices' size; the verification uses the scene's own grid)."""
AVERAGE_RESOLUTION = (12, 8)
"""Largest grid while optimising of a surface whose objective terms are all averages (walls, ceilings,
cylinders): the office's means from 12 × 8 points are within 1.1 % of those from 64 × 64 (16 × 16: 0.6 %; 8 × 8:
5 %, too few points around a cylinder), and its step then costs 1,888 points instead of 3,328 (docs/optimize.md;
tests/optimize/test_solve.py)."""
ACTIVE_SLACK = 0.02
"""A target is an active constraint at the optimum when the optimiser's estimate meets its goal (target with the
margin) by less than this fraction, or misses it."""
GLARE_IDLE_UGR = 3.0
"""The glare constraint joins a round's objective when the round's start is within this many UGR points of a
limit (UGR + 2σ − UGR_L > −3), or after a verification found a UGR short: far from its limit it cannot bind, and
it costs more than an illuminance step (the verification rates UGR in every case)."""
CONVERGED = ("successful", "stalled")
"""Start results that count as converged (``optimise(throw=True)`` raises for any other best start)."""
RESTART_GAIN = 0.01
"""A solver run that lowered J by more than this fraction is restarted where it stopped (see ``_solve``)."""
STALL_STEPS = 20
"""A start whose J fell by less than :data:`STALL_GAIN` over its last this many steps ends there ("stalled")."""
STALL_GAIN = 0.01
"""Least relative fall of J over :data:`STALL_STEPS` steps that keeps a start going: BFGS's own test (changes of
θ and J per step, :data:`RTOL`) lets θ wander along a flat valley (the office's grid start: J within 2 % of its
end from step 40 to its convergence at step 86)."""
ABANDON_AFTER_STEPS = 40
"""Steps a start runs before it may be abandoned (:data:`ABANDON_FACTOR`)."""
ABANDON_FACTOR = 10.0
"""A start whose J, after :data:`ABANDON_AFTER_STEPS` steps, is above this multiple of the best J another start
of the round ended with is abandoned ("abandoned"): in the office with six luminaires from one corner, a random
start stood at 38 times the best after 40 steps and ended, 110 steps later, at 3 times it."""


@dataclass(frozen=True)
class Progress:
    """One solver step, for progress displays.

    Attributes:
        start: Index of the start (0-based); starts: their number; label: the start's name.
        step: Steps taken in this start (0: its initial layout).
        loss: Objective J at the current iterate.
        terms: The objective's terms.
        values: Each term's quantity (surface mean [lx] or soft-min uniformity) at the iterate.
        layout: The current layout.
    """

    start: int
    starts: int
    label: str
    step: int
    loss: float
    terms: tuple[Term, ...]
    values: NDArray[np.float64]
    layout: Layout

    def worst(self, kind: str, task_areas: bool = True) -> float | None:
        """Smallest value/target over the terms of ``kind`` ("average": Ē/target; "uniformity": U) on the task
        areas (workspaces) or, with ``task_areas`` False, on the other surfaces; None if there is none."""
        ratios = [v / t.target if kind == "average" else v for v, t in zip(self.values, self.terms, strict=True)
                  if t.kind == kind and (t.surface_type == "workspace") == task_areas]
        return min(ratios) if ratios else None


@dataclass
class StartResult:
    """One start of the multi-start search.

    Attributes:
        label: "scene" (the scene's own layout), "grid" (a regular grid) or "random k".
        initial: Its first layout (spacing-projected).
        theta: Its last iterate.
        layout: Its last layout.
        loss: Objective J at ``layout``.
        steps: Solver steps taken.
        result: "successful", "stalled" (J had stopped falling: :data:`STALL_GAIN`), "max_steps_reached",
            "failed" (a solver error; non-finite values raise), "abandoned" (far behind a start that had ended:
            :data:`ABANDON_FACTOR`) or, in a batched run, "stopped" (another start met every target first).
        history: J after every step (J at the initial layout first).
        time_s: Wall time [s] (in a batched run, of the lockstep run until this start ended).
    """

    label: str
    initial: Layout
    theta: NDArray[np.float64]
    layout: Layout
    loss: float
    steps: int
    result: str
    history: list[float]
    time_s: float


@dataclass
class Solution:
    """The outcome of :func:`optimise`.

    Attributes:
        layout: The best layout (spacing-projected).
        scene: The input scene with that layout.
        value: Objective J of the best start's final iterate (the optimiser's own estimate).
        result: That start's result (:attr:`StartResult.result`: "successful", "stalled", "max_steps_reached", ...).
        stats: "steps" (best start), "total_steps", "evaluations", "backward_passes", "time_s", "starts".
        history: J per step of the best start.
        starts: Every start's result, in order.
        problem: The optimised problem (coarse grid, fixed paths), e.g. to evaluate other layouts.
        verification: The fresh simulation of ``scene`` (None when not verified).
    """

    layout: Layout
    scene: Scene
    value: float
    result: str
    stats: dict[str, Any]
    history: list[float]
    starts: list[StartResult]
    problem: LayoutProblem
    verification: Verification | None = None


def coarsened(scene: Scene, resolution: tuple[int, int] | None,
              average_resolution: tuple[int, int] | None = None) -> Scene:
    """``scene`` with every measuring surface resampled to at most ``resolution`` (nu, nv) points (None: as is), and
    those whose objective terms are all averages (walls, ceilings, cylinders today) to at most
    ``average_resolution`` too (None: ``resolution`` alone): a mean needs far fewer points than a minimum.

    Surfaces keep their frames, so the grid points follow docs/conventions.md's placement rule at the new size; a
    surface that covers part of its grid (``MeasuringSurface.cells``, e.g. a surrounding band) is kept as it is.
    """
    if resolution is None and average_resolution is None:
        return scene
    surfaces = []
    for s in scene.surfaces:
        caps = [c for c in (resolution, None if _judges_minimum(s.type) else average_resolution) if c is not None]
        nu, nv = (min([s.resolution[k], *(c[k] for c in caps)]) for k in range(2))
        if (nu, nv) == tuple(s.resolution) or s.cells is not None:  # a partial grid (a band) keeps its points
            surfaces.append(s)
            continue
        f = s.frame
        if s.shape == "rect":
            points, normals = rect_points(f["p00"], f["p10"], f["p01"], nu, nv)
        else:
            points, normals = cyl_points(f["top"], f["bottom"], f["radius"], f["axis_x"], f["axis_z"], nu, nv)
        surfaces.append(replace(s, resolution=(nu, nv), points=points, normals=normals))
    return replace(scene, surfaces=surfaces)


def _judges_minimum(surface_type: str) -> bool:
    """Whether an objective term of this surface type (a check with a weight) reads more than the mean (a
    uniformity: E_min of the grid)."""
    return any(rule.metric != AVERAGE and rule.weight is not None for rule in rules_for(surface_type))


def make_solver(solver: str | Any, *, rtol: float = RTOL, atol: float = ATOL) -> Any:
    """An optimistix solver from its name in :data:`SOLVERS` (an optimistix solver object is returned as is).

    Raises:
        KidoError: An unknown name, or optimistix (the ``optimize`` extra) is not installed.
    """
    try:
        import optimistix as optx
    except ImportError as error:
        raise KidoError(f"optimising needs the optional packages jax, optimistix and equinox ({error}): "
                        "pip install 'kido-warp[optimize]'") from None
    if not isinstance(solver, str):
        return solver

    makers = {"bfgs": optx.BFGS, "lm": optx.LevenbergMarquardt, "ncg": optx.NonlinearCG}
    if solver.lower() not in makers:
        raise KidoError(f"unknown solver {solver!r}: choose from {', '.join(SOLVERS)}")
    return makers[solver.lower()](rtol=rtol, atol=atol)


def start_layouts(space: LayoutSpace, count: int, seed: int) -> list[tuple[str, Layout]]:
    """``count`` start layouts: the scene's own, a regular grid over the box, then uniformly random ones (all
    spacing-projected). Only positions differ between starts; with positions fixed there is one start."""
    starts = [("scene", space.project(space.reference))]
    if "position" in space.vary:
        rng = np.random.default_rng(seed)
        if count > 1:
            starts.append(("grid", space.grid_layout()))
        starts += [(f"random {k + 1}", space.random_layout(rng)) for k in range(max(count - 2, 0))]
    return starts[:max(count, 1)]


def optimise(
    scene: Scene,
    task: str | None = None,
    *,
    vary: Collection[str] = ("position",),
    solver: str | Any = "bfgs",
    max_steps: int = 100,
    throw: bool = True,
    limits: Limits = Limits(),
    weights: Weights = Weights(),
    margin: float = DEFAULT_MARGIN,
    fixed: Collection[str] = (),
    starts: int = 3,
    resolution: tuple[int, int] | None = OPTIMISER_RESOLUTION,
    average_resolution: tuple[int, int] | None = AVERAGE_RESOLUTION,
    samples: int = DEFAULT_RECORDED_PATHS,
    bounces: int = DEFAULT_BOUNCES,
    seed: int = 0,
    device: str = DEFAULT_DEVICE,
    requirements: Mapping[str, Requirement] | None = None,
    verify: bool = True,
    verify_samples: int | None = None,
    progress: Callable[[Progress], None] | None = None,
    objective: str = "compliance",
    power_W: ArrayLike | None = None,
    whole_room: bool = True,
    give_up: float | None = None,
    batch_starts: bool | None = None,
) -> Solution:
    """Find a luminaire layout that meets the task's targets on ``scene``'s measuring surfaces.

    Args:
        scene: The scene; its layout is the first start (and the reference for heights and orientations).
        task: Task reference for surfaces without their own (None: the scene's).
        vary: What may change: any of "position", "rotation", "dimming".
        solver: "bfgs", "lm", "ncg" (:data:`SOLVERS`) or an optimistix minimiser / least-squares solver.
        max_steps: Most solver steps per start.
        throw: Raise ``RuntimeError`` when the best start did not converge within ``max_steps``.
        limits: Constraints (box, mounting height, tilt, dimming range, spacing).
        weights: Objective weights.
        margin: Relative raise of every target while optimising.
        fixed: Names of luminaires that stay as they are.
        starts: Number of start layouts (:func:`start_layouts`).
        resolution: Grid cap per measuring surface while optimising (None: the scene's grids).
        average_resolution: Grid cap while optimising of the surfaces whose checks are all averages (None: as
            ``resolution``).
        samples: Recorded paths per point for the indirect light while optimising.
        bounces: Diffuse reflections per recorded path.
        seed: Seed of the verification (``kido simulate --seed``) and the random starts; the recorded paths use
            ``seed + PATHS_SEED_OFFSET``.
        device: Warp device ("cpu", "cuda", "auto").
        requirements: Known tasks (None: the built-in table).
        verify: Simulate the result afresh (``Solution.verification``); while the room then misses a target that
            a wider margin can reach (:func:`widening_helps`), optimise again from the result with twice the
            margin (at most ``VERIFIED_ROUNDS`` rounds).
        verify_samples: Indirect samples per point of the verification run (None: ``kido simulate``'s default).
        progress: Called after every solver step.
        objective: "compliance" or "power" (:data:`OBJECTIVES`). "power" adds "dimming" to ``vary``, weighs the
            energy term by ``power_W``, and ends every round with :func:`trimmed` (the penalty schedule:
            docs/optimize.md).
        power_W: Rated input power of each luminaire [W] (the energy term's shares; None: by flux).
        whole_room: The verified rounds go on while any required check of the room misses, UGR included (False:
            while the task areas miss their targets).
        give_up: A layout whose estimate misses a target by more than this fraction of it is not verified
            (``Solution.verification`` None, ``stats["miss"]`` says which), and a verification that misses one by
            more ends the rounds: no wider margin closes such a gap (None: always verify).
        batch_starts: Run the starts in lockstep, every step of every start in one vmapped solver step whose
            evaluations are one batch of launches (each start its own model and BFGS state); False: one start
            after another. None: batched on CUDA, one after another on the CPU (docs/optimize.md, "Cost of a
            step": on the CPU the chunks already fill the cores, and the vmapped step takes the gradient of every
            start at every step, rejected line-search steps included). Least-squares solvers ("lm") always run
            one after another (their reverse-mode Jacobian would be a vmap inside the starts' vmap).

    Raises:
        KidoError: Bad input: nothing movable, infeasible constraints, no target, an unknown task or solver,
            or an objective that is not finite.
        RuntimeError: ``throw`` and no convergence.
    """
    if max_steps < 1 or starts < 1:
        raise KidoError(f"need max_steps ≥ 1 and starts ≥ 1, got {max_steps} and {starts}")
    if objective not in OBJECTIVES:
        raise KidoError(f"unknown objective {objective!r}: choose from {', '.join(OBJECTIVES)}")
    if objective == "power":
        vary = (*vary, "dimming")
    begin = time.perf_counter()
    space = LayoutSpace(scene, vary, limits, fixed)
    coarse = coarsened(scene, resolution, average_resolution)
    optimistix_solver = make_solver(solver)
    layouts = start_layouts(space, starts, seed)
    together = ((batch_starts if batch_starts is not None else not _is_cpu(device)) and len(layouts) > 1
                and not _least_squares(optimistix_solver))
    results: list[StartResult] = []
    verification, rounds, evaluations, backward, miss = None, 0, 0, 0, (0.0, "")
    glare = _glare_term(coarse, task, requirements, weights, bounces, seed + PATHS_SEED_OFFSET, device)
    glare_on = False
    while rounds < (VERIFIED_ROUNDS if verify else 1):
        rounds += 1
        targets = Objective(coarse, task, requirements, weights=weights, margin=margin, energy="dimming" in space.vary,
                            spacing_pairs=space.pairs, min_spacing=space.min_spacing, power_W=power_W)
        glare_on = glare_on or (glare is not None and glare.constraint(layouts[0][1])[0] > -GLARE_IDLE_UGR)
        problems = [LayoutProblem(space, IlluminanceModel(coarse, bounces=bounces, samples=samples,
                                                          seed=seed + PATHS_SEED_OFFSET + rounds - 1, device=device),
                                  targets, glare if glare_on else None, weights.glare)
                    for _ in range(len(layouts) if together else 1)]  # a round's own paths: the next cannot fit
        round_results = _run_starts(problems, layouts, optimistix_solver, max_steps, progress)  # the same noise
        results += round_results
        k = min(range(len(round_results)), key=lambda k: round_results[k].loss)
        best, problem = round_results[k], problems[k if len(problems) > 1 else 0]
        layout = space.project(best.layout)
        if objective == "power":
            layout = trimmed(problem, layout)
        evaluations += sum(p.evaluations for p in problems)
        backward += sum(p.backward_passes for p in problems)
        if not verify:
            break
        misses = estimate_misses(problem, layout)  # one evaluation of the result for both uses below
        miss = worst_miss(misses)
        if give_up is not None and miss[0] > give_up:
            verification = None
            break
        verification = verify_layout(layout.applied_to(scene), task, requirements, samples=verify_samples,
                                     bounces=bounces, seed=seed, device=device)
        verdict = verification.verdict if whole_room else verification.workspace_verdict
        if verdict in ("pass", None) or margin >= MAX_MARGIN or (
                give_up is not None and _verified_miss(verification) > give_up) or not widening_helps(
                problem, layout, verification, misses, glare is not None and not glare_on, whole_room):
            break
        glare_on = glare_on or (glare is not None and any(g.verdict not in ("pass", None) for g in verification.glare))
        # The estimate met targets that the fresh simulation misses: the search fitted its fixed paths' noise.
        # Go on from where it ended, on new paths and with a wider margin.
        margin = min(2.0 * margin if margin > 0 else MARGIN_STEP, MAX_MARGIN)
        layouts = [(f"{best.label}, margin {margin:.0%}", layout)]
    if throw and best.result not in CONVERGED:
        raise RuntimeError(f"the optimisation did not converge ({best.result}) within {max_steps} steps")
    stats = {"steps": best.steps, "total_steps": sum(r.steps for r in results), "evaluations": evaluations,
             "backward_passes": backward, "time_s": time.perf_counter() - begin, "starts": len(results),
             "rounds": rounds, "margin": margin, "miss": miss[1] if miss[0] > 0 else None, "glare_term": glare_on}
    return Solution(layout, layout.applied_to(scene), best.loss, best.result, stats, best.history, results, problem,
                    verification)


def _least_squares(solver: Any) -> bool:
    """Whether ``solver`` is an optimistix least-squares solver (it works on r, not on J)."""
    import optimistix as optx

    return isinstance(solver, optx.AbstractLeastSquaresSolver)


def _is_cpu(device: str) -> bool:
    """Whether ``device`` ("cpu", "cuda", "auto", ...) resolves to the CPU."""
    from kido_warp.runtime import resolve_device

    return resolve_device(device) == "cpu"


def _glare_term(scene: Scene, task: str | None, requirements: Mapping[str, Requirement] | None, weights: Weights,
                bounces: int, seed: int, device: str) -> Any:
    """The UGR constraint of ``scene`` (``glare_term.GlareTerm``) when it can have one: observers with a UGR_L (the
    scene's, else the standard ones that fit), luminaires with luminous openings, light at the eyes; else None."""
    if weights.glare <= 0 or any(kind_of(lum).positioned and opening(lum) is None for lum in scene.luminaires):
        return None  # a point source has no luminance: no UGR to constrain (nor a rating)
    from kido_warp.optimize.glare_term import GlareTerm

    try:
        term = GlareTerm(scene, requirements=requirements, task=task, device=device, bounces=bounces, seed=seed)
    except KidoError:  # no observer, a luminaire without an opening, or no background light: nothing to constrain
        return None
    return term if np.isfinite(term.limits).any() else None


def estimate_misses(problem: LayoutProblem, layout: Layout) -> list[tuple[float, Term]]:
    """Each objective term's relative miss of its target (without the margin; ≤ 0 where met) in the optimiser's
    estimate at ``layout``."""
    E, _ = problem.evaluate_layout(layout)
    objective = problem.objective
    return [((1.0 if t.direction == "min" else -1.0) * (1.0 - v / t.target), t)
            for t, v in zip(objective.terms, objective.values(E), strict=True)]


def worst_miss(misses: list[tuple[float, Term]]) -> tuple[float, str]:
    """The largest of :func:`estimate_misses` (≤ 0 when every target is met) and a text naming it, e.g.
    "kido_rect_workspace_desk1: Ē ≥ 500 lx missed by 38 % (the optimiser's estimate)"."""
    worst, term = max(misses, key=lambda m: m[0])
    return worst, f"{term.label} missed by {worst:.0%} (the optimiser's estimate)"


def widening_helps(problem: LayoutProblem, layout: Layout, verification: Verification,
                   misses: list[tuple[float, Term]], glare_next: bool, whole_room: bool) -> bool:
    """Whether another round with a wider margin can make ``verification``'s verdict pass (the room's, or the task
    areas' without ``whole_room``): whether every check it misses is one a wider margin can close. Those are a
    check whose estimate at ``layout`` is short of its target by at most the margin (the penalty leaves such
    shortfalls, and the fixed paths' noise can hide one: a wider margin raises what the optimum reaches), and a
    UGR that the next round adds the glare term for (``glare_next``) or whose estimate (the problem's glare term)
    is within the margin of its limit. A check the estimate itself misses by more, or one without a term, is
    beyond the optimiser as posed (positions alone cannot add the flux a ceiling lacks). ``misses``: those of
    :func:`estimate_misses` at ``layout``."""
    margin = problem.objective.margin
    near = {(t.surface, t.quantity) for miss, t in misses if miss <= margin}
    for index, s in enumerate(verification.evaluation.surfaces):
        if not whole_room and s.surface.type != "workspace":
            continue
        if any(c.required and c.verdict not in ("pass", None) and (index, c.quantity) not in near for c in s.checks):
            return False
    if not whole_room or all(g.verdict in ("pass", None) for g in verification.glare):
        return True
    if glare_next:
        return True
    glare = problem.glare
    limits = glare.limits[np.isfinite(glare.limits)] if glare is not None else ()
    return len(limits) > 0 and glare.constraint(layout)[0] <= margin * float(np.min(limits))


def _verified_miss(verification: Verification) -> float:
    """The verification's largest relative miss of a required limit (≤ 0 when every one is met)."""
    misses = [(1.0 if c.rule.direction == "min" else -1.0) * (1.0 - c.value / c.limit)
              for s in verification.evaluation.surfaces for c in s.checks if c.required and c.limit]
    return max(misses, default=0.0)


def constraints(problem: LayoutProblem, E: NDArray[np.float64], verification: Verification | None,
                layout: Layout | None = None) -> list[dict[str, Any]]:
    """Per required check of the verification (with a limit), and per observer with a UGR_L: surface or observer,
    quantity, limit, verified value ± stderr, verdict, ``margin`` (the verified relative slack: (value − limit)/limit
    for a minimum, (limit − value)/limit for a maximum) and ``active`` (the optimiser's estimate at the optimum —
    E [lx], and the UGR + 2σ at ``layout`` when the glare residual was in the problem — presses against the
    target with the margin, within ``ACTIVE_SLACK``; None when the optimiser had no term for the check)."""
    if verification is None:
        return []
    objective = problem.objective
    slack = {(t.surface, t.quantity): float(x) for t, x in zip(objective.terms, objective.slack(E), strict=True)}
    out = []
    for index, s in enumerate(verification.evaluation.surfaces):
        for c in s.checks:
            if not c.required or c.limit is None:
                continue
            sign = 1.0 if c.rule.direction == "min" else -1.0
            estimate = slack.get((index, c.quantity))
            out.append({"surface": s.surface.name, "quantity": c.quantity, "limit": c.limit, "value": c.value,
                        "stderr": c.stderr, "verdict": c.verdict,
                        "margin": sign * (c.value - c.limit) / c.limit if c.limit else None,
                        "estimate_slack": estimate, "active": None if estimate is None else estimate < ACTIVE_SLACK})
    glare = problem.glare if layout is not None else None
    ugr = None if glare is None else glare.forward(layout.position, layout.rotation, layout.dimming) + 2 * (
        glare.stderr(layout))
    for k, g in enumerate(verification.glare):
        if g.UGR_L is None or g.UGR is None:
            continue
        estimate = None
        if ugr is not None and k < len(ugr) and glare.observers[k].name == g.observer.name:
            goal = g.UGR_L * (1.0 - objective.margin)
            estimate = float((goal - ugr[k]) / goal)
        out.append({"surface": g.observer.name, "quantity": "UGR", "limit": g.UGR_L, "value": g.UGR,
                    "stderr": g.UGR_stderr, "verdict": g.verdict, "margin": (g.UGR_L - g.UGR) / g.UGR_L,
                    "estimate_slack": estimate, "active": None if estimate is None else estimate < ACTIVE_SLACK})
    return out


def trimmed(problem: LayoutProblem, layout: Layout) -> Layout:
    """``layout`` with every dimming level multiplied by one factor s, the smallest that meets each average target
    with the margin on the problem's model (``Objective.dimming_scale``: E is linear in the dimming levels, so one
    evaluation gives s exactly), kept within the dimming range and below any maximum's factor. The
    uniformities do not change. Only when every positioned luminaire moves (a fixed one's light would not scale).
    """
    space = problem.space
    if len(space.movable) != sum(kind_of(lum).positioned for lum in space.scene.luminaires):
        return layout
    d = layout.dimming[space.movable]
    if not np.all(d > 0):
        return layout
    E, _ = problem.evaluate_layout(layout)
    problem.evaluations += 1
    lowest, highest = problem.objective.dimming_scale(E)
    if lowest == 0.0:  # no average target: nothing says how much light is enough
        return layout
    d_lo, d_hi = space.limits.dimming
    s = float(np.clip(min(lowest, highest), float(np.max(d_lo / d)), float(np.min(d_hi / d))))
    out = Layout(layout.position, layout.rotation, layout.dimming)
    out.dimming[space.movable] = d * s
    return out


def _run_starts(problems: list[LayoutProblem], layouts: list[tuple[str, Layout]], solver: Any, max_steps: int,
                progress: Callable[[Progress], None] | None) -> list[StartResult]:
    """Optimise from every start layout: with one problem, one start after another; with one problem per start, all
    in lockstep (:func:`_solve`). Stops early once a start meets every target with nothing to trade. Each start's
    result."""
    compiled = _compile(problems, solver)  # once: starts one after another reuse its traces
    if len(problems) > 1:
        return _run_group(problems, list(range(len(layouts))), layouts, compiled, max_steps, progress)
    results: list[StartResult] = []
    for index in range(len(layouts)):
        best = min((r.loss for r in results), default=math.inf)
        results += _run_group(problems, [index], layouts, compiled, max_steps, progress, best)
        if results[-1].loss == 0.0:  # every target met with margin and nothing to trade: no start can do better
            break
    return results


def _run_group(problems: list[LayoutProblem], group: list[int], layouts: list[tuple[str, Layout]],
               compiled: _Compiled, max_steps: int, progress: Callable[[Progress], None] | None, best: float = math.inf,
               ) -> list[StartResult]:
    """Starts ``group`` (indices into ``layouts``; problem s for start ``group[s]``) solved together, given the
    ``best`` J an earlier start ended with; in lockstep, each start's progress is reported when it ends (the lines
    of one start stay together)."""
    begin = time.perf_counter()
    space, objective = problems[0].space, problems[0].objective
    histories: list[list[float]] = [[] for _ in group]
    pending: list[list[Progress]] = [[] for _ in group]

    def on_step(s: int, step: int, theta: NDArray[np.float64]) -> None:
        label = layouts[group[s]][0]
        histories[s].append(_finite_loss(problems[s], theta, label, step))
        if progress is not None:
            layout, E, _ = problems[s].evaluate(theta)
            pending[s].append(Progress(group[s], len(layouts), label, step, histories[s][-1], tuple(objective.terms),
                                       objective.values(E), layout))
            if len(group) == 1:
                on_done(s)

    def on_done(s: int) -> None:
        for p in pending[s]:
            progress(p)
        pending[s].clear()

    thetas = [space.theta(layouts[index][1]) for index in group]
    for s, theta in enumerate(thetas):
        on_step(s, 0, theta)
    results = []
    for s, (theta, result, steps, end) in enumerate(_solve(problems, thetas, compiled, max_steps, on_step, on_done,
                                                            best)):
        label, initial = layouts[group[s]]
        results.append(StartResult(label, initial, theta, space.layout(theta), problems[s].loss(theta), steps, result,
                                   histories[s], end - begin))
    return results


def _finite_loss(problem: LayoutProblem, theta: NDArray[np.float64], label: str, step: int) -> float:
    loss = problem.loss(theta)
    if not math.isfinite(loss):
        where = "at the start" if step == 0 else f"after step {step}"
        raise KidoError(f"the objective is not finite {where} of start {label!r}: the illuminance of layout "
                        f"{np.round(problem.space.layout(theta).position, 3).tolist()} m is not a number")
    return loss


@dataclass(frozen=True)
class _Compiled:
    """A solver's jitted init, step and terminate on the residuals of ``host`` (:func:`_compile`)."""

    host: Any
    init: Any
    step: Any
    terminate: Any


def _compile(problems: list[LayoutProblem], solver: Any) -> _Compiled:
    """The optimistix solver's init, step and terminate on the problems' residuals scaled by an argument: jitted,
    and with several problems vmapped over their stacked starts (``StackedProblems``); built once per round."""
    import equinox as eqx
    import jax
    import jax.numpy as jnp

    together = len(problems) > 1
    host = StackedProblems(problems) if together else problems[0]
    host_residuals = jax_function(host, batched=together)

    def residuals(y, scale):
        return host_residuals(y) * scale

    if _least_squares(solver):
        def fn(y, scale):
            return residuals(y, scale), None

        options = {"jac": "bwd"}  # no forward mode through a custom VJP (docs/design.md, Warp: no forward mode)
        f_struct = jax.ShapeDtypeStruct((host.output_size,), jnp.float32)
    else:
        def fn(y, scale):
            r = residuals(y, scale)
            return 0.5 * jnp.sum(r * r), None

        options = {}
        f_struct = jax.ShapeDtypeStruct((), jnp.float32)
    tags = frozenset()
    functions = (lambda y, scale: solver.init(fn, y, scale, options, f_struct, None, tags),
                 lambda y, state, scale: solver.step(fn, y, scale, options, state, tags),
                 lambda y, state, scale: solver.terminate(fn, y, scale, options, state, tags))
    return _Compiled(host, *(eqx.filter_jit(eqx.filter_vmap(f) if together else f) for f in functions))


def _solve(problems: list[LayoutProblem], thetas0: list[NDArray[np.float64]], compiled: _Compiled, max_steps: int,
           on_step: Callable[[int, int, NDArray[np.float64]], None], on_done: Callable[[int], None] = lambda s: None,
           best: float = math.inf) -> list[tuple[NDArray[np.float64], str, int, float]]:
    """Run an optimistix solver (``compiled``: :func:`_compile` of ``problems``) step by step from each θ₀ (problem
    s from θ₀ₛ, reporting ``on_step(s, step, θ)`` and ``on_done(s)``); per start (θ, result, steps, the time it
    ended [s, ``time.perf_counter``]).

    With several problems the starts run in lockstep: one ``jax.vmap`` of the solver's step over the stacked θ
    (each start its own BFGS state and line search), whose residuals are one call of ``StackedProblems``: every
    start's illuminance and backward pass in one batch of launches. A start that has ended keeps its state and is
    no longer evaluated; when one ends with every target met (J = 0), the others stop ("stopped"). A start ends
    when its J fell by less than :data:`STALL_GAIN` over :data:`STALL_STEPS` steps ("stalled"), and one still
    :data:`ABANDON_FACTOR` times above ``best`` (the least J of a start that ended, here or before) after
    :data:`ABANDON_AFTER_STEPS` steps is abandoned.

    When the solver stops, it is restarted from where it stopped (a fresh, identity Hessian) as long as the
    previous run lowered J by more than ``RESTART_GAIN``: a line search that cannot find a decrease along a
    stale quasi-Newton direction shrinks the step until the Cauchy test reads it as convergence (the office
    with six luminaires from one corner stopped so at J = 0.0198 after 15 halvings; restarted, it went on to
    0.0175, a local minimum: multi-start is the remedy for those).

    The solver sees the residuals divided by √J(θ₀), an objective of 1 at the start: quasi-Newton solvers start
    from an identity Hessian, so the first step is the gradient itself, and its length must suit θ (an O(1)
    change spans the box). Unnormalised, a start near compliance (only the energy term active: J ≈ 5e-3,
    |∇J| ≈ 5e-4) took a first step of 5e-4, which Cauchy termination took for convergence.
    """
    import jax.numpy as jnp
    import optimistix as optx

    count = len(problems)
    together = count > 1
    start_losses = np.array([p.loss(t) for p, t in zip(problems, thetas0, strict=True)])
    host, init, step, terminate = compiled.host, compiled.init, compiled.step, compiled.terminate

    def row(y, s: int) -> NDArray[np.float64]:
        return np.asarray(y[s] if together else y, dtype=np.float64)

    y = jnp.asarray(np.stack(thetas0) if together else thetas0[0], dtype=jnp.float32)
    scale = np.where(start_losses > 0, 1.0 / np.sqrt(np.where(start_losses > 0, start_losses, 1.0)), 1.0)
    scale = jnp.asarray(scale if together else scale[0], dtype=jnp.float32)
    steps, restart_loss = np.zeros(count, dtype=int), start_losses.copy()
    live, ended = start_losses > 0, np.full(count, time.perf_counter())  # J = 0 at the start: nothing to trade
    names = ["successful"] * count
    losses = [[float(loss)] for loss in start_losses]  # J after every step, per start
    if not live.all():  # a start that meets every target at once: the others stop before their first step
        names, live[:] = ["stopped" if loss > 0 else "successful" for loss in start_losses], False
        for s in range(count):
            on_done(s)
    state = init(y, scale)
    while True:
        done, result = terminate(y, state, scale)
        done = np.atleast_1d(np.asarray(done))
        successful = np.atleast_1d(np.asarray(result == optx.RESULTS.successful))
        restart = np.zeros(count, dtype=bool)
        for s in np.flatnonzero(live):
            if not live[s] or (not done[s] and steps[s] < max_steps):  # stopped by another, or going on
                continue
            loss = problems[s].loss(row(y, s))
            if done[s] and steps[s] < max_steps and 0.0 < loss <= (1.0 - RESTART_GAIN) * restart_loss[s]:
                restart[s], restart_loss[s] = True, loss  # the run stopped but still gained (a failed line
                continue  # search also "converges"): restart it from a fresh state
            live[s], ended[s] = False, time.perf_counter()
            names[s] = "max_steps_reached" if not done[s] else "successful" if successful[s] else "failed"
            on_done(s)
            best = min(best, loss)
            if loss == 0.0:  # every target met with margin and nothing to trade: no other start can do better
                for other in np.flatnonzero(live):
                    live[other], ended[other], names[other] = False, time.perf_counter(), "stopped"
                    on_done(other)
        if restart.any():
            state = init(y, scale) if not together else _where(restart, init(y, scale), state)
            continue
        for s in np.flatnonzero(live & (steps >= min(STALL_STEPS, ABANDON_AFTER_STEPS))):
            loss, before = losses[s][-1], losses[s][-1 - STALL_STEPS] if steps[s] >= STALL_STEPS else math.inf
            name = ("stalled" if before - loss < STALL_GAIN * before else
                    "abandoned" if steps[s] >= ABANDON_AFTER_STEPS and loss > ABANDON_FACTOR * best else None)
            if name is not None:
                live[s], ended[s], names[s] = False, time.perf_counter(), name
                best = min(best, loss) if name == "stalled" else best
                on_done(s)
        if not live.any():
            break
        if together:
            host.live = live.copy()
        y_next, state_next, _ = step(y, state, scale)
        y, state = (_where(live, y_next, y), _where(live, state_next, state)) if together else (y_next, state_next)
        for s in np.flatnonzero(live):
            steps[s] += 1
            on_step(s, int(steps[s]), row(y, s))
            losses[s].append(problems[s].loss(row(y, s)))
    return [(row(y, s), names[s], int(steps[s]), float(ended[s])) for s in range(count)]


def _where(mask: NDArray[np.bool_], new: Any, old: Any) -> Any:
    """The pytree ``new`` where ``mask`` (one flag per start, the leading axis of every array leaf), else ``old``."""
    import jax
    import jax.numpy as jnp

    def pick(a, b):
        if not hasattr(a, "ndim") or a.ndim == 0:
            return a
        return jnp.where(jnp.asarray(mask).reshape((-1,) + (1,) * (a.ndim - 1)), a, b)

    return jax.tree_util.tree_map(pick, new, old)
