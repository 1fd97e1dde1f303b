"""``kido optimize``: move, turn and dim luminaires until a scene meets a task's EN 12464-1 targets.

Inputs are checked first (options, requirement files, the output folder, the scene, the constraints and the
targets); a mistake is one line on stderr and exit status 2 with nothing written. The optimiser works on a
coarse grid with fixed recorded paths (their own seed); the verdicts before and after come from fresh
simulations that are exactly ``kido simulate --seed S`` of the two layouts (the scene's grids or
``--resolution``, written into optimized.gltf), so ``kido simulate`` of optimized.gltf gives the reported verdict
on the same device. The output set is written only at the end and replaces DIR as a
whole (:mod:`kido_warp.output_set`: an existing DIR must be empty or an earlier kido output; an interrupted
run leaves it as it was):

    DIR/optimized.gltf    the scene with the new layout (and its photometric files beside it)
    DIR/report.json       settings, before/after layouts, metrics and verdicts, objective history, timings
    DIR/before.png        false-colour overview sheet of the initial layout (with its luminaires)
    DIR/after.png         the same for the optimised layout
    DIR/.kido-output      marker of a kido output folder
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich import box
from rich.console import Console
from rich.table import Table
from rich.text import Text

from kido_warp.cli import app, fail
from kido_warp.cli.options import DEFAULT_BOUNCES, check_options, parse_resolution
from kido_warp.cli.simulate import LOG_WIDTH, VERDICT_STYLES
from kido_warp.evaluation.evaluation import Evaluation, surface_requirements
from kido_warp.evaluation.requirements import builtin_requirements, load_requirements

if TYPE_CHECKING:
    from kido_warp.optimize.catalogue import Product
    from kido_warp.optimize.grids import GridSearch
    from kido_warp.optimize.params import Layout
    from kido_warp.optimize.search import Trial
    from kido_warp.optimize.solve import Progress, Solution
    from kido_warp.optimize.verify import Verification
    from kido_warp.scene.model import Scene

DEFAULT_OUT = Path("kido_optimized")
"""Output folder when --out is not given (relative to the working directory)."""
GLTF_FILE, REPORT_FILE, BEFORE_FILE, AFTER_FILE = "optimized.gltf", "report.json", "before.png", "after.png"


@app.command("optimize")
def optimize(
    scene: Annotated[Path, typer.Argument(help="glTF scene (.gltf/.glb) with luminaires and measuring surfaces.",
                                          show_default=False)],
    task: Annotated[str | None, typer.Option(
        help="EN 12464-1 task reference for surfaces without their own, e.g. 34.2 (default: the scene's).",
        show_default=False)] = None,
    vary: Annotated[str, typer.Option(help="What may change: comma-separated position, rotation, dimming.")
                    ] = "position",
    device: Annotated[str, typer.Option(help="auto, cpu, cuda or cuda:N.")] = "auto",
    seed: Annotated[int, typer.Option(help="Seed of the verification runs (kido simulate --seed) and the random "
                                           "starts; the optimiser's paths use another.")] = 0,
    out: Annotated[Path, typer.Option("--out", "-o", help="Output folder.")] = DEFAULT_OUT,
    solver: Annotated[str, typer.Option(help="bfgs, lm (Levenberg–Marquardt) or ncg (nonlinear CG).")] = "bfgs",
    max_steps: Annotated[int, typer.Option(help="Most solver steps per start.")] = 100,
    starts: Annotated[int, typer.Option(help="Start layouts: the scene's, a regular grid, then random ones.")] = 3,
    samples: Annotated[int, typer.Option(help="Recorded indirect paths per point while optimising.")] = 8,
    verify_samples: Annotated[int | None, typer.Option(
        help="Indirect samples per point of the verification runs; default: kido simulate's rule (every verdict "
        "decided, averages to ±1 %).", show_default=False)] = None,
    bounces: Annotated[int, typer.Option(help="Maximum diffuse reflections per path.")] = DEFAULT_BOUNCES,
    resolution: Annotated[str | None, typer.Option(
        help="Grid of every measuring surface for the verification runs and the sheets, NUxNV or N.",
        show_default=False)] = None,
    opt_resolution: Annotated[str, typer.Option(help="Largest grid per surface while optimising, NUxNV or N.")
                              ] = "16x16",
    min_spacing: Annotated[float | None, typer.Option(
        help="Smallest distance between luminaires in m (default: their footprints do not overlap).",
        show_default=False)] = None,
    max_tilt: Annotated[float, typer.Option(
        help="Largest tilt from the initial direction in degrees (--vary rotation).")] = 30.0,
    dimming_min: Annotated[float, typer.Option(help="Lowest dimming level (--vary dimming).")] = 0.0,
    free_height: Annotated[bool, typer.Option(help="Let the mounting height vary inside the room too.")] = False,
    fix: Annotated[list[str] | None, typer.Option(
        "--fix", help="Name of a luminaire that must stay as it is (repeatable).", show_default=False)] = None,
    weights: Annotated[str | None, typer.Option(
        help="Objective weights, e.g. wall=1,energy=0.5 (average, uniformity, wall, ceiling, cylindrical, energy, "
             "spacing, glare).", show_default=False)] = None,
    margin: Annotated[float, typer.Option(help="Relative raise of every target while optimising.")] = 0.05,
    requirements: Annotated[list[Path] | None, typer.Option(
        "--requirements", help="TOML file with further EN 12464-1 tasks (repeatable).", show_default=False)
                            ] = None,
    catalogue: Annotated[Path | None, typer.Option(
        help="Choose the product and count too: a folder of IES/LDT files or a TOML catalogue (docs/optimize.md); "
             "the scene's luminaires are replaced.", show_default=False)] = None,
    count: Annotated[str | None, typer.Option(
        help="Luminaire counts to search with --catalogue, N or MIN-MAX (default: from the lumen method).",
        show_default=False)] = None,
    objective: Annotated[str, typer.Option(
        help="compliance (meet the targets), power (the lowest installed power in use that meets them; dimming "
             "always varies) or cost (with --catalogue: the lowest installed price, then power).")] = "compliance",
) -> None:
    """Optimise the luminaire layout of SCENE for TASK and write optimized.gltf, report.json and overview sheets."""
    from kido_warp.optimize.objective import Weights
    from kido_warp.optimize.params import VARIABLES, Limits
    from kido_warp.optimize.search import OBJECTIVES, count_range

    check_options(samples=verify_samples, bounces=bounces, device=device)
    for name, value in (("--max-steps", max_steps), ("--starts", starts), ("--samples", samples)):
        if value < 1:
            raise fail(f"{name} must be at least 1, got {value}")
    if not (math.isfinite(max_tilt) and math.isfinite(dimming_min)):
        raise fail("--max-tilt and --dimming-min must be numbers")
    variables = tuple(v.strip() for v in vary.split(",") if v.strip())
    unknown = sorted(set(variables) - set(VARIABLES))
    if unknown or not variables:
        raise fail(f"--vary takes a comma-separated list of {', '.join(VARIABLES)}, got {vary!r}")
    if objective not in OBJECTIVES:
        raise fail(f"--objective takes one of {', '.join(OBJECTIVES)}, got {objective!r}")
    if objective == "cost" and catalogue is None:
        raise fail("--objective cost needs --catalogue (the prices come from a TOML catalogue)")
    if objective in ("power", "cost") and "dimming" not in variables:
        variables = (*variables, "dimming")  # dimming is what trades power against margin
    if count is not None and catalogue is None:
        raise fail("--count needs --catalogue (the count of a fixed set of luminaires is the scene's)")
    if fix and catalogue is not None:
        raise fail("--fix cannot be combined with --catalogue (the scene's luminaires are replaced)")
    counts = count_range(count)
    grid = parse_resolution(resolution)
    coarse = parse_resolution(opt_resolution)
    objective_weights = Weights(**_parse_weights(weights))
    limits = Limits(free_height=free_height, max_tilt_deg=max_tilt, dimming=(dimming_min, 1.0),
                    min_spacing_m=min_spacing)
    table = builtin_requirements()
    for path in requirements or []:
        table = load_requirements(path, table)

    from kido_warp.optimize.catalogue import load_catalogue
    from kido_warp.optimize.search import check_catalogue
    from kido_warp.optimize.solve import make_solver
    from kido_warp.output_set import check_output_folder, replace_folder
    from kido_warp.scene.gltf import load_scene, require_simulatable

    make_solver(solver)  # an unknown name fails here
    check_output_folder(out)
    start = time.perf_counter()
    products = load_catalogue(catalogue) if catalogue is not None else None
    if products is not None:
        check_catalogue(products, objective)  # a product without wattage or price fails before any work
    original = load_scene(scene)
    model = load_scene(scene, resolution_override=grid) if grid is not None else original
    load_s = time.perf_counter() - start
    require_simulatable(model)
    surface_requirements(model, table, task=task)  # unknown task references fail before any work
    power_W = _scene_watts(model) if objective == "power" and products is None else None

    from kido_warp.optimize.search import search_catalogue
    from kido_warp.optimize.solve import optimise
    from kido_warp.optimize.verify import verify_layout
    from kido_warp.runtime import resolve_device

    console = Console(stderr=True)
    settings: dict[str, Any] = {
        "vary": list(variables), "solver": solver, "max_steps": max_steps, "starts": starts, "samples": samples,
        "verify_samples": verify_samples, "bounces": bounces, "seed": seed, "resolution_override": grid,
        "optimiser_resolution": coarse, "limits": {"min_spacing_m": min_spacing, "max_tilt_deg": max_tilt,
                                                   "dimming_min": dimming_min, "free_height": free_height},
        "fixed": list(fix or []), "weights": vars(objective_weights), "margin": margin, "task_override": task,
        "requirement_files": [str(p) for p in requirements or []], "objective": objective,
        "catalogue": None if catalogue is None else str(catalogue), "count": count}
    common = dict(vary=variables, solver=solver, max_steps=max_steps, weights=objective_weights, margin=margin,
                  resolution=coarse, samples=samples, bounces=bounces, seed=seed, device=resolve_device(device),
                  verify_samples=verify_samples, progress=_step_printer(console))
    search = None
    if products is not None:
        search = search_catalogue(model, task, products, counts=counts, objective=objective, limits=limits,
                                  requirements=table, on_trial=_trial_printer(console),
                                  on_grids=_grids_printer(console), **common)
        solution = search.solution
    else:
        solution = optimise(model, task, throw=False, limits=limits, fixed=fix or (), starts=starts,
                            requirements=table, objective=objective, power_W=power_W, **common)
    start_samples = START_SAMPLES if verify_samples is None else verify_samples
    console.print(f"simulating the start layout for the comparison (kido simulate --seed {seed} --samples "
                  f"{start_samples})", soft_wrap=True)
    before = verify_layout(model, task, table, samples=start_samples, bounces=bounces, seed=seed,
                           device=solution.problem.model.device)
    after = solution.verification
    total_s = time.perf_counter() - start

    stdout = Console()
    if not stdout.is_terminal:
        stdout.width = LOG_WIDTH  # a log file or pipe: one table row per line
    stdout.print(_comparison(before.evaluation, after.evaluation, str(scene)))
    for label, v in (("before", before), ("after", after)):
        stdout.print(Text(f"{label}: task areas {v.workspace_verdict or '—'}, room {v.verdict or '—'}",
                          style=VERDICT_STYLES.get(v.verdict or "", "")))
    if after.verdict not in ("pass", None) and solution.stats["miss"]:
        stdout.print(f"beyond the optimiser as posed: {solution.stats['miss']}; no wider margin reaches it"
                     f"{'' if 'dimming' in variables else ' (--vary position,dimming may)'}", soft_wrap=True)
    report = _report(str(scene), model, solution, before, after, settings, load_s=load_s, total_s=total_s)
    if search is not None:
        trial = search.trial
        report["catalogue"] = {"chosen": search.product.name, "count": search.count, "objective": objective,
                               "price": trial.price, "start": trial.start, "layout": trial.layout,
                               "time_s": search.time_s, "products": [r.document() for r in search.products]}
        price = "" if trial.price is None else f", price {trial.price:g}"
        stdout.print(f"chosen: {search.count} × {search.product.name} ({search.product.file.name}), "
                     f"{_watts_text(report['power_W'])} in use of {_watts_text(report['installed_W'])} installed"
                     f"{price} ({trial.layout}, from the {trial.start})")
    files = _output_files(replace(original, luminaires=solution.scene.luminaires), report, before, after,
                          title=str(scene))
    written = replace_folder(out, files)
    stats = solution.stats
    stdout.print(f"{stats['total_steps']} steps over {stats['starts']} starts ({stats['evaluations']} evaluations) "
                 f"in {stats['time_s']:.1f} s on {solution.problem.model.device}; total {total_s:.1f} s")
    stdout.print(f"wrote {len(written)} files to {out}/")


START_SAMPLES = 32
"""Indirect samples per point of the start layout's run (the "before" of the comparison) when the verification
follows kido simulate's stop rule: the start is only compared, never declared compliant, and a start far from
compliance can keep that rule going to its cap (867 s of a 1,140 s default run on the CPU, for the office's
clustered start). Its verdicts carry their error bars and may read "uncertain"."""


def _scene_watts(scene: Scene) -> list[float]:
    """Rated input power of every luminaire [W] (0 for directional lights), for ``--objective power``."""
    from kido_warp.evaluation.energy import luminaire_watts
    from kido_warp.scene.kinds import kind_of

    watts = [luminaire_watts(lum) if kind_of(lum).positioned else 0.0 for lum in scene.luminaires]
    unknown = [lum.name for lum, w in zip(scene.luminaires, watts, strict=True) if w is None]
    if unknown:
        raise fail(f"--objective power needs every luminaire's wattage: the photometric file of {unknown[0]!r} "
                   "states none")
    return [float(w) for w in watts]


def _watts_text(watts: float | None) -> str:
    return "? W" if watts is None else f"{watts:.1f} W"


def _trial_printer(console: Console) -> Callable[[Product, Trial], None]:
    """A callback of the catalogue search printing one line per count tried."""

    def report(product: Product, trial: Trial) -> None:
        outcome = "complies" if trial.compliant else f"fails: {trial.reason}"
        power = "" if trial.power_W is None else f", {trial.power_W:.1f} W in use"
        console.print(f"[bold]{product.name} × {trial.count}[/bold]: {outcome}{power} ({trial.time_s:.1f} s)",
                      highlight=False, soft_wrap=True)

    return report


def _grids_printer(console: Console) -> Callable[[Product, GridSearch], None]:
    """A callback of the catalogue search printing one line per product's regular-grid search."""

    def report(product: Product, grids: GridSearch) -> None:
        best = grids.best[0] if grids.best else None
        outcome = (f"best regular grid {best.nx} × {best.nz} at dimming {best.dimming:.3f}" if best else
                   f"no regular grid can comply ({'; '.join(grids.failures[:2]) or 'none fits'})")
        console.print(f"[bold]{product.name}[/bold]: {outcome} ({grids.screened} grids screened, {grids.estimated} "
                      f"estimated, {grids.skipped} skipped for their direct uniformity, {grids.time_s:.1f} s)",
                      highlight=False, soft_wrap=True)

    return report


def _parse_weights(text: str | None) -> dict[str, float]:
    """``name=value,...`` → a dict for :class:`Weights` (unknown names and non-numbers fail)."""
    from dataclasses import fields

    from kido_warp.optimize.objective import Weights

    known = [f.name for f in fields(Weights)]
    parsed: dict[str, float] = {}
    for item in (text or "").split(","):
        if not item.strip():
            continue
        name, sep, value = item.partition("=")
        name = name.strip()
        try:
            number = float(value)
        except ValueError:
            number = math.nan
        if not sep or name not in known or not math.isfinite(number):
            raise fail(f"--weights takes name=value pairs with names from {', '.join(known)}, got {item.strip()!r}")
        parsed[name] = number
    return parsed


def _step_printer(console: Console) -> Callable[[Progress], None]:
    """A progress callback printing one line per solver step: objective and the worst task-area values."""
    current = {"start": None}

    def report(p: Progress) -> None:
        if (p.start, p.label) != current["start"]:  # a new start, or a verified round's new run from one
            current["start"] = (p.start, p.label)
            console.print(f"[bold]start {p.start + 1}/{p.starts}[/bold] ({p.label})")
        parts = [f"  step {p.step:4d}", f"J = {p.loss:.6f}"]
        for label, value in (("task areas: worst Ē/Ē_m", p.worst("average")), ("U_o ≈", p.worst("uniformity")),
                             ("other surfaces: worst Ē/Ē_m", p.worst("average", task_areas=False))):
            if value is not None:
                parts.append(f"{label} {value:.3f}")
        console.print("   ".join(parts), highlight=False, soft_wrap=True)

    return report


def _comparison(before: Evaluation, after: Evaluation, title: str) -> Table:
    """Before/after table: per surface its requirement, average, uniformity and verdict."""
    from kido_warp.evaluation.summary import requirement_text

    table = Table(title=title, title_justify="left", box=box.SIMPLE_HEAD, pad_edge=False)
    for heading in ("Surface", "Requirement", "Ē before", "Ē after", "U_o before", "U_o after", "before", "after"):
        table.add_column(heading, overflow="fold")
    for b, a in zip(before.surfaces, after.surfaces, strict=True):
        table.add_row(b.surface.name, requirement_text(b), f"{b.metrics.E_avg:.1f}", f"{a.metrics.E_avg:.1f}",
                      f"{b.metrics.U_o:.2f}", f"{a.metrics.U_o:.2f}",
                      Text(b.verdict or "—", style=VERDICT_STYLES.get(b.verdict or "", "")),
                      Text(a.verdict or "—", style=VERDICT_STYLES.get(a.verdict or "", "")))
    return table


def _layout_entries(scene: Scene, layout: Layout) -> list[dict[str, Any]]:
    """Per luminaire: name, photometric file (None for KHR lights), position [m], rotation, dimming."""
    return [{"name": lum.name, "file": lum.ies_path, "position": p.tolist(), "rotation": q.tolist(),
             "dimming": float(d)}
            for lum, p, q, d in zip(scene.luminaires, layout.position, layout.rotation, layout.dimming, strict=True)]


def _power(scene: Scene) -> tuple[float | None, float | None]:
    """(installed W, W in use: Σ rated W × dimming) of the scene's luminaires; None where a file states none."""
    from kido_warp.evaluation.energy import energy

    e = energy(scene)
    return e.installed_W, e.dimmed_W


def _verification_entry(v: Verification) -> dict[str, Any]:
    from kido_warp.evaluation.verdict import compliant

    r = v.result
    return {
        "verdict": v.verdict, "compliant": compliant(v.verdict), "workspace_verdict": v.workspace_verdict,
        "samples": int(r.samples), "bounces": int(r.bounces), "seed": int(r.seed), "time_s": float(r.time_s),
        "effects": {k: bool(x) for k, x in r.effects.items()},
        "surfaces": [{
            "name": s.surface.name, "type": s.surface.type, "resolution": [int(n) for n in s.surface.resolution],
            "task": s.requirement.ref if s.requirement else None, "E_avg": s.metrics.E_avg, "E_min": s.metrics.E_min,
            "E_max": s.metrics.E_max, "U_o": s.metrics.U_o, "stderr_avg": s.metrics.stderr_avg,
            "stderr_U_o": s.metrics.stderr_U_o, "verdict": s.verdict, "compliant": s.compliant,
            "checks": [c.document() for c in s.checks],
        } for s in v.evaluation.surfaces],
        "glare": [g.document() for g in v.glare],
    }


def _report(path: str, scene: Scene, solution: Solution, before: Verification, after: Verification,
            settings: dict[str, Any], *, load_s: float, total_s: float) -> dict[str, Any]:
    """The content of report.json (``scene``: the input scene; ``solution.scene``: the optimised one, which has
    other luminaires after a catalogue search)."""
    from kido_warp.optimize.params import Layout
    from kido_warp.optimize.solve import constraints

    problem = solution.problem
    E, residuals = problem.evaluate_layout(solution.layout)
    values = problem.objective.values(E)
    terms = [{"label": t.label, "kind": t.kind, "target": t.target, "value": float(v), "residual": float(x)}
             for t, v, x in zip(problem.objective.terms, values, residuals, strict=False)]  # then energy, spacing
    initial = Layout.of(scene)
    space = problem.space
    same = len(scene.luminaires) == len(solution.scene.luminaires)
    installed_before, power_before = _power(scene)
    installed_W, power_W = _power(solution.scene)
    return {
        "scene": path,
        "device": problem.model.device,
        "settings": settings,
        "result": solution.result,
        "iterations": int(solution.stats["steps"]),
        "total_steps": int(solution.stats["total_steps"]),
        "evaluations": int(solution.stats["evaluations"]),
        "backward_passes": int(solution.stats["backward_passes"]),
        "optimiser_time_s": float(solution.stats["time_s"]),
        "rounds": int(solution.stats["rounds"]),
        "margin": float(solution.stats["margin"]),
        "miss": solution.stats["miss"],
        "load_s": load_s,
        "time_s": total_s,
        "installed_W": installed_W,
        "power_W": power_W,
        "installed_W_before": installed_before,
        "power_W_before": power_before,
        "objective": float(solution.value),
        "objective_history": [float(x) for x in solution.history],
        "terms": terms,
        "constraints": constraints(problem, E, after, solution.layout),
        "starts": [{"label": s.label, "objective": float(s.loss), "steps": s.steps, "result": s.result,
                    "time_s": s.time_s, "objective_history": [float(x) for x in s.history],
                    "initial_layout": _layout_entries(solution.scene, s.initial)} for s in solution.starts],
        "layout": {"before": _layout_entries(scene, initial),
                   "after": _layout_entries(solution.scene, solution.layout)},
        "spacing_m": {"minimum": space.min_spacing, "before": _closest(space, initial) if same else None,
                      "after": _closest(space, solution.layout)},
        "flux_in_use": {"before": float(Layout.of(scene).dimming @ _flux_share(scene)),
                        "after": float(problem.objective.flux_share @ solution.layout.dimming)},
        "before": _verification_entry(before),
        "after": _verification_entry(after),
    }


def _flux_share(scene: Scene) -> Any:
    """Each luminaire's share of the scene's installed luminous flux."""
    import numpy as np

    from kido_warp.scene.kinds import kind_of

    flux = np.array([kind_of(lum).flux(lum) for lum in scene.luminaires])
    return flux / flux.sum() if flux.sum() > 0 else flux


def _closest(space: Any, layout: Layout) -> float | None:
    """Smallest distance of a constrained pair [m], None without pairs."""
    distances = space.spacing(layout)
    return float(distances.min()) if len(distances) else None


def _output_files(scene: Scene, report: dict[str, Any], before: Verification, after: Verification, *,
                  title: str) -> dict[str, bytes]:
    """Every output file's content by its path in the output folder, report.json last (module docstring)."""
    from kido_warp.evaluation.plots import overview_figure, png_bytes
    from kido_warp.scene.export import gltf_files

    files = gltf_files(scene, GLTF_FILE)
    for name, v, when in ((BEFORE_FILE, before, "before"), (AFTER_FILE, after, "after")):  # with the luminaires
        files[name] = png_bytes(overview_figure(v.evaluation, f"{title}: {when}", v.glare, v.scene))
    files[REPORT_FILE] = (json.dumps(report, indent=2, allow_nan=False) + "\n").encode()
    return files
