"""The catalogue search: which product, how many, where and at what dimming, so that the fresh verification
passes at the lowest installed power in use (or the lowest installed price).

1. **The best regular grid of every product** (``grids.best_grids``, estimates on coarse grids with few
   samples: what a planner would lay out by hand): the grid shape and uniform dimming of the lowest power (with
   ``objective="cost"``: the fewest luminaires, then power) that can comply.
2. **Warm start**: products in order of their grid's estimate; each is optimised by
   :func:`~kido_warp.optimize.solve.optimise` from its grid at the grid's dimming (poses and dimming, the power
   objective) and judged by its fresh verification: every required check of every surface and every observer's
   UGR (``Verification.verdict``, the room verdict of ``kido simulate``). The grid is a feasible point of the
   problem, so the optimiser can only improve on it: when its layout fails the verification, or uses more power
   than the grid was estimated at, the grid itself is verified (``kido simulate``'s rule too) and the better of
   the two that passes is the product's answer. Either is **re-dimmed on its verification**: E and σ are linear
   in the dimming, so the one factor that puts the tightest verified average at its limit + 2σ (plus
   ``VERIFY_MARGIN``, the grids' own rule) scales every dimming level (down when it passed with room to spare,
   up when it missed averages only), and the re-dimmed layout is verified afresh.
   A product whose grid is estimated at more than ``RIVAL_RATIO`` × the best verified answer so far is not
   optimised (its grid is recorded). With ``objective="cost"``, a compliant answer is followed by one count
   fewer (optimised from ``catalogue.with_product``'s grid), and so on down while they comply.
3. Only when no product has a regular grid that can comply does every product get the **count search**: the
   smallest compliant count by probing upward from the smallest count of the range (doubling until a count
   complies) and bisecting between the last count that failed and the first that complied, each count
   optimised from ``catalogue.with_product``'s grid.

Among every compliant answer the one with the lowest verified power in use wins (``Σ W·dimming``), then the
fewest luminaires; with ``objective="cost"`` the lowest installed price (N × price), then power
(docs/optimize.md).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from kido_warp.errors import KidoError
from kido_warp.evaluation.requirements import Requirement
from kido_warp.optimize.catalogue import Product, lumen_method_counts, with_product
from kido_warp.optimize.grids import (
    GRID_RESOLUTION,
    Grid,
    GridSearch,
    average_dimming,
    best_grids,
    glare_reason,
    grid_scene,
    uniformity_reason,
)
from kido_warp.optimize.params import Layout, Limits
from kido_warp.optimize.solve import Solution, optimise
from kido_warp.optimize.verify import Verification, verify_layout
from kido_warp.scene.model import Scene

OBJECTIVES = ("compliance", "power", "cost")
"""What the catalogue search minimises: nothing but the targets' shortfalls (then the verified power), the
verified power in use, or the installed price (N × price, then the verified power)."""
GIVE_UP = 0.15
"""A count whose optimised layout misses a target by more than this fraction of it, on the optimiser's estimate
or on the fresh verification, fails without further verified rounds (``optimise``'s ``give_up``): the
estimate's noise (8 recorded paths per point) is a few per cent, and a wider margin cannot add 15 % of light."""
VERIFY_MARGIN = 0.02
"""Dimming above what a run says is needed, for the verification that follows (a grid's estimate or a layout's
re-dimming on its verification): the next run's noise and its finer grid reaching closer to a surface's edge."""
TRIM_GAIN = 0.01
"""A passing layout is re-dimmed (and verified again) only when that saves more than this fraction."""
RIVAL_RATIO = 1.25
"""A product whose best grid is estimated at more than this × the best verified answer so far (power, or price
with ``objective="cost"``) is not optimised: the optimiser improves on its start grid by a few to some tens of
per cent (docs/inverse_design.md)."""
MAX_GRID_ESTIMATES = 24
"""Most short indirect runs per product in the grid search (the grids are taken best bound first)."""


@dataclass
class Trial:
    """One count of one product, optimised and verified.

    Attributes:
        count: Number of luminaires.
        compliant: Whether the fresh verification passed every required check.
        reason: Why it failed: the failing checks (or why no layout could be made); None when compliant.
        installed_W: N × the product's rated power [W] (None without wattage).
        power_W: Σ rated power × dimming of the verified layout [W] (None without wattage or layout).
        time_s: Wall time of its optimisation and verification [s].
        solution: The optimiser's solution (None when no layout could be made).
        start: Where the optimiser started, e.g. "regular grid 8 × 1, dimming 0.908" or "count search".
        layout: Which layout is the answer: "optimised" or "regular grid" (the start, when the optimiser's layout
            failed or used more power), with ", dimming × s on its verification" when re-dimmed.
        price: N × the product's price (None without price).
    """

    count: int
    compliant: bool
    reason: str | None
    installed_W: float | None
    power_W: float | None
    time_s: float
    solution: Solution | None = field(default=None, repr=False)
    start: str = "count search"
    layout: str = "optimised"
    price: float | None = None

    def document(self) -> dict[str, Any]:
        """The trial as report.json's ``catalogue.products[].tried`` gives it."""
        return {"count": self.count, "compliant": self.compliant, "reason": self.reason,
                "installed_W": self.installed_W, "power_W": self.power_W, "price": self.price,
                "start": self.start, "layout": self.layout, "time_s": self.time_s}


@dataclass
class ProductResult:
    """The search over one product.

    Attributes:
        product: The product.
        counts: The range searched (smallest, largest).
        trials: Every count tried, in the order tried.
        objective: What the search minimises (:data:`OBJECTIVES`).
        grids: Its regular-grid search (None when not run).
        note: Why it was not optimised (None when it was).
    """

    product: Product
    counts: tuple[int, int]
    trials: list[Trial]
    objective: str = "power"
    grids: GridSearch | None = None
    note: str | None = None

    @property
    def best(self) -> Trial | None:
        """The compliant trial of the lowest cost (:func:`cost_key`), None if none complied."""
        passed = [t for t in self.trials if t.compliant]
        return min(passed, key=lambda t: cost_key(t, self.objective)) if passed else None

    @property
    def failure(self) -> str:
        """Why the product has no answer: the largest count's failing check, or the note."""
        if not self.trials:
            return self.note or "not tried"
        last = max(self.trials, key=lambda t: t.count)
        return f"× {last.count}: {last.reason}"

    def document(self) -> dict[str, Any]:
        """report.json's ``catalogue.products[]`` entry."""
        best, grids = self.best, self.grids
        best_grid = grids.best[0] if grids is not None and grids.best else None
        return {"name": self.product.name, "file": str(self.product.file), "watts": self.product.watts,
                "price": self.product.price, "flux_lm": self.product.flux_lm, "counts": list(self.counts),
                "smallest_compliant_count": min((t.count for t in self.trials if t.compliant), default=None),
                "best_count": best.count if best else None, "note": self.note,
                "grid": None if grids is None else {
                    "best": None if best_grid is None else {
                        "nx": best_grid.nx, "nz": best_grid.nz, "count": best_grid.count,
                        "dimming": best_grid.dimming, "power_W": best_grid.power_W},
                    "screened": grids.screened, "estimated": grids.estimated, "skipped": grids.skipped,
                    "failures": grids.failures,
                    "time_s": grids.time_s},
                "tried": [t.document() for t in self.trials]}


@dataclass
class CatalogueSolution:
    """The outcome of :func:`search_catalogue`.

    Attributes:
        product: The chosen product.
        count: Its number of luminaires.
        solution: The optimiser's solution at that count (its scene has the chosen luminaires).
        products: The search over every product, in catalogue order.
        time_s: Wall time of the whole search [s].
    """

    product: Product
    count: int
    solution: Solution
    products: list[ProductResult]
    time_s: float

    @property
    def trial(self) -> Trial:
        """The chosen trial."""
        return next(r.best for r in self.products if r.product is self.product)


def failed_checks(verification: Verification) -> list[str]:
    """The required checks that did not pass, e.g. "kido_rect_ceiling_main: Ē_m,ceiling 94.1 < 100 lx" or
    "kido_obs_auto_1: UGR 21.3 > 19"."""
    out = []
    for s in verification.evaluation.surfaces:
        for c in s.checks:
            if c.required and c.limit is not None and c.verdict != "pass":
                relation = ("<" if c.rule.direction == "min" else ">") if c.verdict == "fail" else "≈"
                out.append(f"{s.surface.name}: {c.rule.label} {c.value:.3g} {relation} {c.rule.limit_text(c.limit)}"
                           f"{' (uncertain)' if c.verdict == 'uncertain' else ''}")
    for g in verification.glare:
        if g.verdict not in ("pass", None):
            out.append(f"{g.observer.name}: UGR {g.UGR:.1f} {'>' if g.verdict == 'fail' else '≈'} {g.UGR_L:g}"
                       f"{' (uncertain)' if g.verdict == 'uncertain' else ''}")
    return out


def count_range(text: str | None) -> tuple[int, int] | None:
    """``--count``'s N or MIN-MAX as (smallest, largest); None for None.

    Raises:
        KidoError: Not a count or a range of counts ≥ 1.
    """
    if text is None:
        return None
    low, sep, high = text.strip().partition("-")
    try:
        counts = (int(low), int(high) if sep else int(low))
    except ValueError:
        counts = (0, 0)
    if not 1 <= counts[0] <= counts[1]:
        raise KidoError(f"--count takes N or MIN-MAX with 1 ≤ MIN ≤ MAX, got {text!r}")
    return counts


def check_catalogue(products: Sequence[Product], objective: str) -> None:
    """Refuse a catalogue the objective cannot rank.

    Raises:
        KidoError: No product, an unknown objective, ``power`` with a product without wattage, or ``cost`` with one
            without price.
    """
    if not products:
        raise KidoError("the catalogue is empty")
    if objective not in OBJECTIVES:
        raise KidoError(f"unknown objective {objective!r}: choose from {', '.join(OBJECTIVES)}")
    for needed, attribute, key in (("power", "watts", "wattage"), ("cost", "price", "price")):
        unknown = [p.name for p in products if getattr(p, attribute) is None]
        if objective == needed and unknown:
            raise KidoError(f"--objective {needed} needs every product's {key}: {', '.join(unknown)} states none "
                            f"(give {attribute} in a TOML catalogue)")


def search_catalogue(scene: Scene, task: str | None, products: Sequence[Product], *,
                     counts: tuple[int, int] | None = None, objective: str = "compliance",
                     limits: Limits = Limits(), requirements: Mapping[str, Requirement] | None = None,
                     on_trial: Callable[[Product, Trial], None] | None = None,
                     on_grids: Callable[[Product, GridSearch], None] | None = None,
                     **options: Any) -> CatalogueSolution:
    """The product and count (and the layout) of the lowest verified cost that complies (module docstring).

    Args:
        scene: The room; its luminaires are replaced (their mounting height, orientation and maintenance factor
            are kept: ``catalogue.with_copies``).
        task: Task reference for surfaces without their own (None: the scene's).
        products: The catalogue.
        counts: (smallest, largest) count to search (None: per product, ``lumen_method_counts``).
        objective: "compliance", "power" or "cost" (:data:`OBJECTIVES`).
        limits: Constraints of every layout.
        requirements: Known tasks (None: the built-in table).
        on_trial: Called after every count tried.
        on_grids: Called after every product's regular-grid search.
        **options: Passed to :func:`~kido_warp.optimize.solve.optimise` (vary, solver, steps, samples, device …).

    Raises:
        KidoError: :func:`check_catalogue`'s refusals, or no product complies at any count of the range (the
            message names each product's failing check).
    """
    check_catalogue(products, objective)
    begin = time.perf_counter()
    search = _Search(scene, task, objective, limits, requirements, on_trial, options,
                     {p.name: p.price for p in products})
    spans = {p.name: counts or lumen_method_counts(scene, p, task, requirements) for p in products}
    grids = {}
    for product in products:
        grids[product.name] = search.grids(product, spans[product.name])
        if on_grids is not None:
            on_grids(product, grids[product.name])
    results = {p.name: ProductResult(p, spans[p.name], [], objective, grids[p.name]) for p in products}
    seeded = sorted((p for p in products if grids[p.name].best), key=lambda p: search.grid_key(grids[p.name].best[0]))
    for product in seeded:
        result, grid = results[product.name], grids[product.name].best[0]
        answers = [r.best for r in results.values() if r.best is not None]
        if answers:
            best = min(cost_key(t, objective)[0] for t in answers)
            if search.grid_key(grid)[0] > RIVAL_RATIO * best:
                result.note = (f"not optimised: its best grid ({grid.label}) is estimated at "
                               f"{search.grid_key(grid)[0]:.4g}, over {RIVAL_RATIO:g} × the best answer's {best:.4g}")
                continue
        result.trials.append(search.from_grid(product, grid))
        if objective == "cost":  # fewer luminaires cost less: down from the grid's count while they comply
            while result.trials[-1].compliant and result.trials[-1].count > spans[product.name][0]:
                result.trials.append(search.count_trial(product, result.trials[-1].count - 1))
    for product in products:
        if not seeded:  # no regular grid can comply: the count search, from with_product's grids
            results[product.name].trials = _smallest_compliant(
                spans[product.name], lambda n, product=product: search.count_trial(product, n))
        elif not grids[product.name].best:
            failures = "; ".join(grids[product.name].failures[:2]) or "no grid fits the room"
            results[product.name].note = f"no regular grid can comply ({failures}); not optimised"
    ordered = [results[p.name] for p in products]
    passed = [r for r in ordered if r.best is not None]
    if not passed:
        raise KidoError("no product complies at any count tried: " + "; ".join(
            f"{r.product.name} {r.failure}" for r in ordered))
    chosen = min(passed, key=lambda r: cost_key(r.best, objective))
    return CatalogueSolution(chosen.product, chosen.best.count, chosen.best.solution, ordered,
                             time.perf_counter() - begin)


def cost_key(trial: Trial, objective: str) -> tuple[float, float, int]:
    """What the search minimises: the installed price with ``objective="cost"`` (∞ without), else the verified
    power in use [W] (∞ without wattage); then power, then the count."""
    power = trial.power_W if trial.power_W is not None else math.inf
    price = trial.price if trial.price is not None else math.inf
    return (price if objective == "cost" else power, power, trial.count)


def _scaled(solution: Solution) -> str:
    """", dimming × 0.93 on its verification" after ``_Search._redimmed`` re-dimmed it, else ""."""
    s = solution.stats.get("dimming_scale")
    return "" if s is None else f", dimming × {s:.3f} on its verification"


def _smallest_compliant(span: tuple[int, int], attempt: Callable[[int], Trial]) -> list[Trial]:
    """Every trial of the search for the smallest compliant count in ``span``: upward by doubling from its
    smallest count until one complies (or the largest fails), then bisection between the last failure and the
    first success."""
    low, high = span
    trials: dict[int, Trial] = {}
    failed, n = low - 1, low
    while True:
        trials[n] = attempt(n)
        if trials[n].compliant or n == high:
            break
        failed, n = n, min(2 * n, high)
    passed = n if trials[n].compliant else None
    while passed is not None and passed - failed > 1:
        middle = (failed + passed) // 2
        trials[middle] = attempt(middle)
        failed, passed = (failed, middle) if trials[middle].compliant else (middle, passed)
    return list(trials.values())


class _Search:
    """The trials of one catalogue search (one scene, task, objective and set of optimiser options)."""

    def __init__(self, scene: Scene, task: str | None, objective: str, limits: Limits,
                 requirements: Mapping[str, Requirement] | None, on_trial: Callable[[Product, Trial], None] | None,
                 options: dict[str, Any], prices: Mapping[str, float | None]) -> None:
        self.scene, self.task, self.objective, self.limits = scene, task, objective, limits
        self.requirements, self.on_trial, self.options, self.prices = requirements, on_trial, options, prices
        self.inner = "power" if objective == "cost" else objective  # a count's price is fixed: spend least power
        self.verify_options = {key: options[key] for key in ("bounces", "seed", "device") if key in options}
        self.verify_options["samples"] = options.get("verify_samples")

    def grids(self, product: Product, span: tuple[int, int]) -> GridSearch:
        """The product's best regular grid by estimate (``grids.best_grids``)."""
        return best_grids(self.scene, product, counts=span, task=self.task, requirements=self.requirements,
                          device=self.options.get("device", "cpu"), seed=self.options.get("seed", 0),
                          resolution=self.options.get("resolution") or GRID_RESOLUTION,
                          max_estimates=MAX_GRID_ESTIMATES, by_cost=self.objective == "cost")

    def grid_key(self, grid: Grid) -> tuple[float, float]:
        """A grid's estimate as :func:`cost_key` ranks answers (price or power, then power)."""
        price = self.prices.get(grid.product)
        power = grid.power_W if grid.power_W is not None and math.isfinite(grid.power_W) else math.inf
        if self.objective == "cost":
            return (grid.count * price if price is not None else math.inf, power)
        return (power, power)

    def _verify(self, scene: Scene) -> Verification:
        return verify_layout(scene, self.task, self.requirements, **self.verify_options)

    def _optimise(self, start: Scene, product: Product, count: int) -> Solution:
        watts = None if product.watts is None else [product.watts] * count + [0.0] * (len(start.luminaires) - count)
        return optimise(start, self.task, objective=self.inner, limits=self.limits, requirements=self.requirements,
                        power_W=watts, starts=1, throw=False, give_up=GIVE_UP, **self.options)

    def _trial(self, product: Product, count: int, solution: Solution | None, begin: float, *, start: str,
               layout: str = "optimised", reason: str | None = None) -> Trial:
        """The trial of ``solution`` (its verification decides), reported to ``on_trial``."""
        installed = None if product.watts is None else count * product.watts
        price = None if product.price is None else count * product.price
        power = None
        if solution is not None:
            power = None if product.watts is None else float(product.watts * solution.layout.dimming[:count].sum())
            if solution.verification is None:  # the estimate is far short: not worth a fresh simulation
                reason = solution.stats["miss"]
            else:
                reason = "; ".join(failed_checks(solution.verification)) or None
                if reason is None and solution.verification.verdict != "pass":
                    reason = f"verdict {solution.verification.verdict}"
        trial = Trial(count, reason is None, reason, installed, power, time.perf_counter() - begin, solution,
                      start, layout, price)
        if self.on_trial is not None:
            self.on_trial(product, trial)
        return trial

    def count_trial(self, product: Product, count: int) -> Trial:
        """One count of the count search, optimised from ``with_product``'s grid."""
        begin = time.perf_counter()
        try:
            start = with_product(self.scene, product, count, self.limits)
        except KidoError as error:  # the count does not fit the room
            return self._trial(product, count, None, begin, start="count search", reason=str(error))
        return self._trial(product, count, self._optimise(start, product, count), begin, start="count search")

    def from_grid(self, product: Product, grid: Grid) -> Trial:
        """The product's answer from its best grid (module docstring, step 2)."""
        begin = time.perf_counter()
        dimming = min(1.0, grid.dimming * (1 + VERIFY_MARGIN))
        start_scene = grid_scene(self.scene, product, grid.nx, grid.nz, dimming)
        label = f"{grid.label}, dimming {dimming:.3f}"
        count = grid.count
        solution = self._redimmed(self._optimise(start_scene, product, count), count)
        optimised = self._trial(product, count, solution, begin, start=label, layout="optimised" + _scaled(solution))
        if optimised.compliant and (optimised.power_W is None or optimised.power_W <= dimming * grid.installed_W):
            return optimised
        # The optimiser's layout failed, or spends more than its start: judge the start itself by the same rule.
        stats = {key: x for key, x in solution.stats.items() if key != "dimming_scale"}
        kept = self._redimmed(replace(solution, layout=Layout.of(start_scene), scene=start_scene,
                                      verification=self._verify(start_scene), stats={**stats, "kept_start": True}),
                              count)
        grid_trial = self._trial(product, count, kept, begin, start=label, layout="regular grid" + _scaled(kept))
        candidates = [t for t in (optimised, grid_trial) if t.compliant] or [optimised]
        return min(candidates, key=lambda t: cost_key(t, self.objective))

    def _redimmed(self, solution: Solution, count: int) -> Solution:
        """A verified layout with every dimming level scaled by the factor s its verification says puts the
        tightest average at its limit + 2σ, plus ``VERIFY_MARGIN`` (the grids' rule; E and σ are linear in the
        dimming), and verified afresh (``stats["dimming_scale"]`` s). Done when the layout passed and s saves more
        than ``TRIM_GAIN``, or when it failed only on averages that s ≤ 1/max dimming meets with every UGR still
        within its limit; otherwise, or when the re-dimmed layout fails, the layout is returned as it was."""
        v = solution.verification
        if v is None:
            return solution
        d = solution.layout.dimming[:count]
        s = average_dimming(v.evaluation) * (1 + VERIFY_MARGIN)
        s = max(s, float(self.limits.dimming[0] / d.min())) if d.min() > 0 else math.inf
        passed = v.verdict == "pass"
        if passed and not s < 1 - TRIM_GAIN:
            return solution
        if not passed and (not math.isfinite(s) or s * d.max() > 1 or uniformity_reason(v.evaluation)
                           or glare_reason(v.glare, s)):
            return solution
        layout = Layout(solution.layout.position, solution.layout.rotation, solution.layout.dimming)
        layout.dimming[:count] = d * s
        scene = layout.applied_to(solution.scene)
        verification = self._verify(scene)
        if verification.verdict != "pass":
            return solution
        return replace(solution, layout=layout, scene=scene, verification=verification,
                       stats={**solution.stats, "dimming_scale": s})
