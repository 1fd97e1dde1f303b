"""The best regular grid of a product: what a planner lays out by hand, and the catalogue search's warm start.

For one product and every nx × nz grid (cell centres of the room's plan, at the scene's mounting height and
orientation: ``catalogue.with_copies``' luminaires, moved) whose count lies in the search's range and whose pitch
keeps the luminaires' footprints apart:

1. **Direct screening** (exact direct pass on the task areas, grids coarsened): the dimming d_dir that direct
   light alone needs to meet the task areas' averages. Illuminance is linear in the dimming and indirect light
   only adds to it, so the needed dimming is at least d_dir·(1 − s), s the largest indirect share of the task
   areas' average (``MAX_INDIRECT_SHARE`` until grids of the product are estimated, then ``SHARE_SLACK`` above
   the largest measured). Grids are taken in order of that lower bound on the objective (power: N·W·d; cost:
   the count, then power) and dropped once it exceeds the best found.
2. **UGR, then a short indirect run**: the UGR at full output first (its fixed path count; a fraction of a
   second against the short run's seconds), and UGR(d) = UGR(1) + 8·log₁₀ d (CIE 117: L² ∝ d², L_b ∝ d) falls
   with the dimming, so a grid whose UGR + 2σ is over a limit even at the step-1 bound d_dir·(1 − s) is out
   without an indirect run. Otherwise a short run (``samples`` paths per point on the coarse grids): with
   E(d) = d·E(1) and σ(d) = d·σ(1), the uniform dimming that just meets every average at its verdict's ±2σ is
   d = max limit / (value − 2σ) over the average checks; the uniformities do not change with d. A grid can
   comply if d ≤ 1 and every other check (and the UGR) passes at d. A grid whose direct light on the task areas is
   no more uniform (worst U_o relative to its limit, from step 1) than that of an estimated grid of the product
   that failed a uniformity is not estimated: indirect light evens the field out by much the same share on every
   grid of a product, so it would fail too (a screen, not a bound: the open plan's comets on 4 × N grids, desk
   U_o 0.42–0.46, would otherwise take every short run before the 10 × 6 grid is reached).

The grids are estimates, not verdicts: the caller verifies (``kido simulate``'s run of the grid at d plus a
margin: tests/benchmarks/bench_inverse_design.py; the catalogue search: ``search``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from kido_warp.evaluation.checks import AVERAGE
from kido_warp.evaluation.evaluation import Evaluation, evaluate
from kido_warp.evaluation.glare import Glare
from kido_warp.evaluation.requirements import Requirement
from kido_warp.evaluation.verdict import COVERAGE_K
from kido_warp.optimize.catalogue import Product, lumen_method_counts, template, with_copies
from kido_warp.optimize.params import HORIZONTAL, Layout
from kido_warp.optimize.solve import coarsened
from kido_warp.scene.kinds import footprint_radius
from kido_warp.scene.model import Scene

MAX_INDIRECT_SHARE = 0.6
"""Largest share of the task areas' average that indirect light may supply, for the screening bound."""
SHARE_SLACK = 0.1
"""Once grids of a product are estimated, the bound uses the largest share measured on them plus this (at most
``MAX_INDIRECT_SHARE``): the share depends on the room and the product's distribution far more than on the grid
(measured: 0.23–0.33 in the office, 0.07–0.19 in the open plan; docs/inverse_design.md)."""
UGR_PER_DECADE = 8.0
"""UGR change per decade of uniform dimming (CIE 117: 8·log₁₀ of L²/L_b)."""
GRID_SAMPLES = 32
"""Indirect paths per point of a grid's short run."""
GRID_RESOLUTION = (16, 16)
"""Largest grid per measuring surface of the screening and the short runs."""


@dataclass
class Grid:
    """One regular grid of one product and its estimated outcome.

    Attributes:
        product: The product's name.
        nx, nz: Luminaires along world x and world z.
        d_direct: Dimming that direct light alone needs for the task areas' averages (may exceed 1).
        installed_W: N × rated W (nan without wattage).
        dimming: Uniform dimming that just meets every check with indirect light (None: cannot comply, or not
            estimated; see ``reason``).
        reason: Why it cannot comply (None when it can, or when not estimated).
        share: Indirect share of the task areas' average (from the short run).
        u_direct: The direct light's worst uniformity on the task areas relative to its limit (min U_o/U_o,limit
            over their uniformity checks; inf without one).
        uniformity_failed: Whether the short run failed a uniformity (which no dimming changes).
    """

    product: str
    nx: int
    nz: int
    d_direct: float
    installed_W: float
    dimming: float | None = None
    reason: str | None = None
    share: float | None = None
    u_direct: float = math.inf
    uniformity_failed: bool = False

    @property
    def count(self) -> int:
        """Number of luminaires."""
        return self.nx * self.nz

    @property
    def power_W(self) -> float | None:
        """Σ W × dimming at the estimated dimming [W] (None when it cannot comply)."""
        return None if self.dimming is None else self.installed_W * self.dimming

    @property
    def label(self) -> str:
        """e.g. "regular grid 8 × 1"."""
        return f"regular grid {self.nx} × {self.nz}"


@dataclass
class GridSearch:
    """The grids of one product: the estimated ones that can comply, best first, and what the search cost.

    Attributes:
        best: Grids that can comply by their estimate, best first (at most ``keep``).
        screened: Grids screened by direct light; estimated: grids given a short indirect run; skipped: grids
            not estimated for their direct light's uniformity.
        failures: Why estimated grids cannot comply, e.g. "4 × 2: needs dimming 1.02 > 1" (the first five).
        time_s: Wall time [s].
    """

    best: list[Grid]
    screened: int
    estimated: int
    skipped: int
    failures: list[str] = field(default_factory=list)
    shares: list[float] = field(default_factory=list)
    time_s: float = 0.0


def grid_scene(scene: Scene, product: Product, nx: int, nz: int, dimming: float = 1.0) -> Scene:
    """``scene`` with nx × nz of ``product`` at the cell centres of the room's plan (world x, z: the bounding
    box of its geometry), all dimmed to ``dimming``; directional lights stay."""
    fresh = with_copies(scene, product, nx * nz)
    lo, hi = scene.bounds()
    layout = Layout.of(fresh)
    for k in range(nx * nz):
        row, col = divmod(k, nx)
        layout.position[k, HORIZONTAL[0]] = lo[0] + (col + 0.5) * (hi[0] - lo[0]) / nx
        layout.position[k, HORIZONTAL[1]] = lo[2] + (row + 0.5) * (hi[2] - lo[2]) / nz
    layout.dimming[: nx * nz] = dimming
    return layout.applied_to(fresh)


def shapes(scene: Scene, product: Product, counts: tuple[int, int]) -> list[tuple[int, int]]:
    """The nx × nz grids with a count in ``counts`` (smallest, largest) whose pitch keeps footprints apart."""
    smallest, largest = counts
    lo, hi = scene.bounds()
    width, depth = hi[0] - lo[0], hi[2] - lo[2]
    gap = 2 * footprint_radius(replace(template(scene), photometry=product.photometry))
    return [(nx, nz) for nx in range(1, largest + 1) for nz in range(1, largest // nx + 1)
            if smallest <= nx * nz <= largest and (nx == 1 or width / nx > gap) and (nz == 1 or depth / nz > gap)]


def average_dimming(evaluation: Evaluation, k: float = COVERAGE_K) -> float:
    """Uniform dimming that just meets every required average of a run at ±kσ, relative to the run's (inf: one
    is dark)."""
    need = 0.0
    for check in (c for s in evaluation.surfaces for c in s.checks):
        if check.required and check.limit is not None and check.rule.metric == AVERAGE:
            low = check.value - k * check.stderr
            need = max(need, math.inf if low <= 0 else check.limit / low)
    return need


def uniformity_reason(evaluation: Evaluation) -> str | None:
    """Why a run fails a check that uniform dimming does not change (a uniformity); None if none."""
    for surface in evaluation.surfaces:
        for check in surface.checks:
            if check.required and check.rule.metric != AVERAGE and check.verdict not in ("pass", None):
                return f"{surface.surface.name} {check.rule.label} {check.value:.2f} ({check.verdict})"
    return None


def illuminance_dimming(evaluation: Evaluation) -> tuple[float | None, str | None]:
    """(d, why not) from a full-output run: d meets every required average at its verdict's ±2σ; None with the
    reason when a dimming-independent check (a uniformity) is not a pass, or d > 1."""
    reason = uniformity_reason(evaluation)
    if reason is not None:
        return None, reason
    need = average_dimming(evaluation)
    return (need, None) if need <= 1 else (None, f"needs dimming {need:.2f} > 1")


def glare_reason(glare: list[Glare], dimming: float) -> str | None:
    """Why the ratings of a full-output run fail at uniform ``dimming`` (UGR + 2σ above a limit); None if none."""
    for g in glare:
        if g.UGR_L is None or (g.UGR is None and g.verdict == "pass"):  # no limit, or nothing in view
            continue
        if g.UGR is None:
            return f"{g.observer.name} UGR unknown ({g.note})"
        at_d = g.UGR + UGR_PER_DECADE * math.log10(dimming) + COVERAGE_K * g.UGR_stderr
        if at_d > g.UGR_L:
            return f"{g.observer.name} UGR + 2σ {at_d:.1f} > {g.UGR_L:g}"
    return None


def needed_dimming(evaluation: Evaluation, glare: list[Glare]) -> tuple[float | None, str | None]:
    """(d, why not) from a full-output run: :func:`illuminance_dimming`, then the UGR at d (:func:`glare_reason`)."""
    need, reason = illuminance_dimming(evaluation)
    if need is None:
        return None, reason
    reason = glare_reason(glare, need)
    return (need, None) if reason is None else (None, reason)


class _Runner:
    """The screening and short runs of one scene (coarse grids, one device, task and requirements)."""

    def __init__(self, scene: Scene, task: str | None, requirements: Mapping[str, Requirement] | None,
                 device: str, samples: int, seed: int, resolution: tuple[int, int]) -> None:
        self.scene, self.task, self.requirements = scene, task, requirements
        self.device, self.samples, self.seed = device, samples, seed
        self.coarse = coarsened(scene, resolution)
        self.tasks = replace(self.coarse, surfaces=[s for s in self.coarse.surfaces if s.type == "workspace"])

    def _evaluate(self, model: Scene, result: Any) -> Evaluation:
        return evaluate(model, result, self.requirements, task=self.task)

    def screen(self, product: Product, nx: int, nz: int) -> Grid:
        """Step 1: the dimming direct light alone needs on the task areas."""
        from kido_warp.simulation import Simulation

        model = grid_scene(self.tasks, product, nx, nz)
        result = Simulation(model, bounces=0, device=self.device).run(samples=0)
        evaluation = self._evaluate(model, result)
        ratios = [c.value / c.limit for s in evaluation.surfaces for c in s.checks
                  if c.required and c.limit and c.rule.metric != AVERAGE and c.rule.direction == "min"]
        watts = product.watts if product.watts is not None else math.nan
        return Grid(product.name, nx, nz, average_dimming(evaluation, k=0.0), nx * nz * watts,
                    u_direct=min(ratios, default=math.inf))

    def estimate(self, grid: Grid, product: Product, least_dimming: float) -> Grid:
        """Step 2: the UGR at full output, then (unless it fails even at ``least_dimming``) a short indirect run
        and the UGR at the dimming that run says is needed."""
        from kido_warp.glare import GLARE_SAMPLES, simulate_glare
        from kido_warp.simulation import Simulation

        model = grid_scene(self.coarse, product, grid.nx, grid.nz)
        simulation = Simulation(model, device=self.device, seed=self.seed)
        glare = simulate_glare(model, self.requirements, task=self.task, device=simulation.device,
                               samples=GLARE_SAMPLES, seed=self.seed, device_scene=simulation.device_scene)
        grid.reason = glare_reason(glare, least_dimming)
        if grid.reason is not None:  # UGR falls with the dimming: it fails at whatever the grid needs
            return grid
        result = simulation.run(samples=self.samples)
        evaluation = self._evaluate(model, result)
        grid.uniformity_failed = uniformity_reason(evaluation) is not None
        grid.dimming, grid.reason = needed_dimming(evaluation, glare)
        tasks = np.concatenate([np.arange(*result.surface_slice(i).indices(result.E_lux.size))
                                for i, s in enumerate(model.surfaces) if s.type == "workspace"])
        grid.share = 1.0 - float(result.E_direct_lux[tasks].mean() / result.E_lux[tasks].mean())
        return grid


def _key(grid: Grid, by_cost: bool, d: float) -> tuple[float, ...]:
    """What the search ranks grids by at dimming ``d``: power (N·W·d), or with ``by_cost`` the count first."""
    power = grid.installed_W * d if math.isfinite(grid.installed_W) else d * grid.count
    return (grid.count, power) if by_cost else (power,)


def best_grids(scene: Scene, product: Product, *, counts: tuple[int, int] | None = None, task: str | None = None,
               requirements: Mapping[str, Requirement] | None = None, device: str = "cpu",
               samples: int = GRID_SAMPLES, seed: int = 0, resolution: tuple[int, int] = GRID_RESOLUTION,
               keep: int = 1, max_estimates: int | None = None, by_cost: bool = False) -> GridSearch:
    """The product's best regular grids by estimate (module docstring), best first.

    Args:
        scene: The room (its luminaires give the mounting height, orientation and maintenance factor).
        product: The product.
        counts: (smallest, largest) count (None: ``catalogue.lumen_method_counts``).
        task, requirements: As ``kido simulate``'s.
        device: Warp device.
        samples: Indirect paths per point of the short runs.
        seed: Their seed.
        resolution: Largest grid per measuring surface of the runs.
        keep: How many grids that can comply to return.
        max_estimates: Most short runs (None: as many as the bound allows); the grids are taken best bound first.
        by_cost: Rank by count, then power (the installed price of one product), instead of by power.
    """
    begin = time.perf_counter()
    runner = _Runner(scene, task, requirements, device, samples, seed, resolution)
    counts = counts or lumen_method_counts(scene, product, task, requirements)
    grids = [runner.screen(product, nx, nz) for nx, nz in shapes(scene, product, counts)]
    best: list[Grid] = []
    estimated, skipped, share = 0, 0, MAX_INDIRECT_SHARE
    for grid in sorted(grids, key=lambda g: _key(g, by_cost, g.d_direct)):
        bound = grid.d_direct * (1 - share)
        if bound > 1:
            continue  # even the largest indirect share leaves it short at full output
        if len(best) >= keep and _key(grid, by_cost, bound) >= _key(best[-1], by_cost, best[-1].dimming):
            break  # no later grid can beat the kept ones
        if grid.u_direct <= max((g.u_direct for g in grids if g.uniformity_failed), default=-math.inf):
            skipped += 1
            continue
        if max_estimates is not None and estimated >= max_estimates:
            break
        runner.estimate(grid, product, bound)
        estimated += 1
        seen = [g.share for g in grids if g.share is not None]  # none yet if the UGR ruled the grid out
        share = min(MAX_INDIRECT_SHARE, max(seen) + SHARE_SLACK) if seen else share
        if grid.dimming is not None:
            best = sorted([*best, grid], key=lambda g: _key(g, by_cost, g.dimming))[:keep]
    return GridSearch(best, len(grids), estimated, skipped,
                      [f"{g.nx} × {g.nz}: {g.reason}" for g in grids if g.reason][:5],
                      [g.share for g in grids if g.share is not None], time.perf_counter() - begin)
