"""One scene's job, as ``kido simulate`` runs it: check the input, load, simulate, evaluate, write the output set.

:func:`simulate_scene` is the single code path of a simulation run, shared by ``kido simulate`` and each task
of ``kido batch``. Every input is checked before anything is simulated (options, requirement files, the output
folder, the scene and its task references); a mistake raises a one-line :class:`~kido_warp.errors.KidoError`
with nothing written. The output set replaces the output folder as a whole, all or nothing
(:mod:`kido_warp.output_set`).
"""

from __future__ import annotations

import math
import re
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any

from kido_warp.defaults import DEFAULT_BOUNCES
from kido_warp.errors import KidoError, KidoWarning
from kido_warp.evaluation.colour_rendering import ColourRendering
from kido_warp.evaluation.energy import Energy
from kido_warp.evaluation.evaluation import Evaluation
from kido_warp.evaluation.glare import Glare
from kido_warp.evaluation.requirements import Requirement, builtin_requirements, find_requirement, load_requirements
from kido_warp.result import SimulationResult
from kido_warp.scene.model import Scene

if TYPE_CHECKING:  # matplotlib: imported only where outputs are made
    from kido_warp.evaluation.outputs import ReportMaker

Progress = Callable[[SimulationResult, "int | None"], None]
"""Called with the result so far and the cap on samples per point (None: the stop rule is an error or a time)."""
_DEVICE = re.compile(r"^(auto|cpu|cuda(:\d+)?)$")
HOURS_PER_YEAR = 8760.0


@dataclass(frozen=True)
class SimulateOptions:
    """The settings of a simulation run (``kido simulate``'s options); checked on construction.

    Attributes:
        samples: Cap on indirect samples per point; None: no cap unless no other stop option is given either, then
            the default rule (every verdict decided, averages to ±1 % at 2σ, or the device's sample cap).
        bounces: Maximum diffuse reflections per path (0: direct light only).
        seed: Random seed (same seed, same device: bitwise the same result).
        device: "auto", "cpu", "cuda" or "cuda:N".
        target_error: Stop once every surface average has this relative standard error (e.g. 0.01).
        time_limit: Stop after this much simulation time [s].
        resolution: Grid (nu, nv) of every measuring surface, replacing the scene's; None keeps the scene's.
        requirements: TOML files with further EN 12464-1 tasks, applied in order.
        task: Task reference for surfaces without their own (replaces the scene-level one).
        strict: Sanity findings (and the loader's warnings) are bad input: nothing is simulated.
        operating_hours: Annual operating time [h] for the LENI (None: no LENI).
        report: Also write ``report.pdf``, the planner's report (:mod:`kido_warp.report`), in the same output set.

    Raises:
        KidoError: A value is out of range (one line naming the option).
    """

    samples: int | None = None
    bounces: int = DEFAULT_BOUNCES
    seed: int = 0
    device: str = "auto"
    target_error: float | None = None
    time_limit: float | None = None
    resolution: tuple[int, int] | None = None
    requirements: tuple[Path, ...] = field(default=())
    task: str | None = None
    strict: bool = False
    operating_hours: float | None = None
    report: bool = False

    def __post_init__(self) -> None:
        if self.samples is not None and self.samples < 1:
            raise KidoError(f"--samples must be at least 1, got {self.samples}")
        if self.bounces < 0:
            raise KidoError(f"--bounces must be 0 (direct light only) or more, got {self.bounces}")
        if not _DEVICE.match(self.device):
            raise KidoError(f"--device must be auto, cpu, cuda or cuda:N, got {self.device!r}")
        if self.target_error is not None and not (math.isfinite(self.target_error) and self.target_error > 0):
            raise KidoError(f"--target-error must be a positive relative error (e.g. 0.01), got {self.target_error}")
        if self.time_limit is not None and not (math.isfinite(self.time_limit) and self.time_limit > 0):
            raise KidoError(f"--time-limit must be a positive number of seconds, got {self.time_limit}")
        if self.operating_hours is not None and not (math.isfinite(self.operating_hours)
                                                     and 0 < self.operating_hours <= HOURS_PER_YEAR):
            raise KidoError(f"--operating-hours must lie in (0, {HOURS_PER_YEAR}] hours a year, "
                            f"got {self.operating_hours}")
        if self.resolution is not None and (len(self.resolution) != 2 or min(self.resolution) < 1):
            raise KidoError(f"--resolution must be two positive integers NUxNV, got {self.resolution}")
        object.__setattr__(self, "requirements", tuple(Path(p) for p in self.requirements))

    def settings(self) -> dict[str, Any]:
        """The run settings recorded under ``"settings"`` in results.json, with the kido version that ran them
        (``kido report`` reads only its own version's results)."""
        from kido_warp import __version__

        return {"kido_version": __version__, "target_error": self.target_error, "time_limit_s": self.time_limit,
                "resolution_override": self.resolution, "task_override": self.task,
                "requirement_files": [str(p) for p in self.requirements], "strict": self.strict,
                "operating_hours": self.operating_hours}

    @property
    def default_rule(self) -> bool:
        """No stop option was given: the run is sized to its question (:mod:`kido_warp.evaluation.stopping`)."""
        return self.samples is None and self.target_error is None and self.time_limit is None

    def requirement_table(self) -> dict[str, Requirement]:
        """The built-in EN 12464-1 rows extended (or overridden) by :attr:`requirements`, in order."""
        table = builtin_requirements()
        for path in self.requirements:
            table = load_requirements(path, table)
        return table


@dataclass
class SceneRun:
    """What one simulation run produced (the output set is already written).

    Attributes:
        scene: The scene file as given.
        evaluation: The evaluated measuring surfaces.
        result: The simulation result (samples, timings, device).
        load_s: Wall time of loading the scene [s].
        written: The files written, ``results.json`` last.
        decided: With the default stop rule: whether it was met (False: the sample cap ended the run).
        pending: Why it was not met ("" when it was, or without the default rule).
        glare: The UGR at each observer.
        energy: Installed power and efficacy.
        colour_rendering: The R_a check of each luminaire product.
        warnings: The loader's warnings and the sanity findings, one line each.
    """

    scene: str
    evaluation: Evaluation
    result: SimulationResult
    load_s: float
    written: list[Path]
    decided: bool | None = None
    pending: str = ""
    glare: list[Glare] = field(default_factory=list)
    energy: Energy | None = None
    colour_rendering: list[ColourRendering] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def simulate_scene(path: str | PathLike[str], out_dir: str | PathLike[str], options: SimulateOptions, *,
                   progress: Progress | None = None) -> SceneRun:
    """Run ``kido simulate`` on one scene: check, load, simulate, evaluate, write ``out_dir`` (all or nothing).

    With no stop option the run stops once every verdict is decided and every surface average is known to ±1 %
    at 2σ, or at the device's sample cap. Warnings (the loader's and the sanity findings) are issued as
    :class:`~kido_warp.errors.KidoWarning` and listed in results.json; with ``options.strict`` they are bad input.

    Args:
        path: The glTF scene (.gltf/.glb).
        out_dir: The output folder: new, empty or an earlier kido output (replaced as a whole).
        options: The run settings.
        progress: Called after the direct light and after every batch of samples.

    Raises:
        KidoError: Bad input (requirement files, output folder, scene, task references, observers, and with
            ``strict`` any warning): one line, nothing written.
    """
    from kido_warp.evaluation.colour_rendering import colour_rendering_checks
    from kido_warp.evaluation.energy import energy
    from kido_warp.evaluation.evaluation import evaluate, surface_requirements
    from kido_warp.evaluation.outputs import output_files, results_document
    from kido_warp.evaluation.stopping import default_sample_cap, run_default
    from kido_warp.output_set import check_output_folder, replace_folder
    from kido_warp.scene.gltf import load_scene, require_simulatable

    table = options.requirement_table()
    check_output_folder(out_dir)
    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", KidoWarning)
        model = load_scene(path, resolution_override=options.resolution)
    load_s = time.perf_counter() - start
    require_simulatable(model)
    surface_requirements(model, table, task=options.task)  # unknown task references fail here, before simulating

    from kido_warp.glare import observers_of, simulate_glare  # imports Warp: only once the input is good
    from kido_warp.sanity import scene_findings
    from kido_warp.simulation import Simulation

    simulation = Simulation(model, bounces=options.bounces, device=options.device, seed=options.seed)
    observers = observers_of(model, simulation.device_scene)  # a bad observer of the scene fails here
    direct = simulation.run(samples=0).E_direct_lux  # the direct light, kept for the run, serves the checks
    found = [str(w.message) for w in caught if issubclass(w.category, KidoWarning)]
    found += [str(f) for f in scene_findings(model, device_scene=simulation.device_scene, direct_lux=direct)]
    if options.strict and found:
        raise KidoError(f"{path}: {found[0]} ({len(found)} warning(s); --strict refuses them)")
    for line in found:
        warnings.warn(line, KidoWarning, stacklevel=2)
    if options.default_rule:
        cap = default_sample_cap(simulation.device)
        report = None if progress is None else (lambda result: progress(result, cap))
        result, rule = run_default(simulation, model, table, task=options.task, progress=report)
        decided, pending = rule.met, rule.pending
    else:
        report = None if progress is None else (lambda result: progress(result, options.samples))
        result = simulation.run(samples=options.samples, target_error=options.target_error,
                                time_limit=options.time_limit, progress=report)
        decided, pending = None, ""
    evaluation = evaluate(model, result, table, task=options.task)
    with warnings.catch_warnings(record=True) as caught:  # a rating left at its sample cap says so
        warnings.simplefilter("always", KidoWarning)
        glare = simulate_glare(model, table, task=options.task, device=simulation.device, bounces=options.bounces,
                               seed=options.seed, observers=observers, device_scene=simulation.device_scene)
    late = [str(w.message) for w in caught if issubclass(w.category, KidoWarning)]
    if options.strict and late:
        raise KidoError(f"{path}: {late[0]} ({len(late)} warning(s); --strict refuses them)")
    for line in late:
        warnings.warn(line, KidoWarning, stacklevel=2)
    found += late
    task = options.task or model.task
    rendering = colour_rendering_checks(model, find_requirement(task, table) if task else None)
    power = energy(model, operating_hours=options.operating_hours)
    document = results_document(evaluation, result, scene=str(path), load_s=load_s, settings=options.settings(),
                                glare=glare, energy=power, colour_rendering=rendering, warnings=found)
    report = _report_maker(document, model, evaluation, table) if options.report else None
    files = output_files(evaluation, document, title=str(path), glare=glare, model=model, report=report)
    written = replace_folder(out_dir, files)
    return SceneRun(scene=str(path), evaluation=evaluation, result=result, load_s=load_s, written=written,
                    decided=decided, pending=pending, glare=glare, energy=power, colour_rendering=rendering,
                    warnings=found)


def _report_maker(document: dict[str, Any], model: Scene, evaluation: Evaluation,
                  table: dict[str, Requirement]) -> ReportMaker:
    """What renders the run's report (from ``document``, the future results.json) out of the PNGs' plans."""
    from kido_warp import __version__
    from kido_warp.report import report_pdf, run_record

    record = run_record(document, model, evaluation, table)
    return lambda plans: report_pdf(record, __version__, plans=plans)


def optimize_scene(path: str | PathLike[str], out_dir: str | PathLike[str], options: SimulateOptions,
                   optimize: dict[str, Any]) -> list[Path]:
    """Run ``kido optimize`` on one scene into ``out_dir`` (optimized.gltf, report.json, before/after sheets).

    ``options`` gives the task, device, seed, bounces, verification resolution and requirement files;
    ``optimize`` the other ``kido optimize`` options by their parameter names (e.g. ``{"vary": "position,dimming",
    "starts": 2}``). The command's terminal output is discarded.

    Returns:
        The files written.

    Raises:
        KidoError: An unknown optimiser option, or any input ``kido optimize`` rejects (its one-line message).
    """
    import contextlib
    import inspect
    import io

    import typer

    from kido_warp.cli.optimize import optimize as command

    own = {"task": options.task, "device": options.device, "seed": options.seed, "bounces": options.bounces,
           "requirements": list(options.requirements) or None,
           "resolution": None if options.resolution is None else "{}x{}".format(*options.resolution)}
    allowed = set(inspect.signature(command).parameters) - {"scene", "out"}
    unknown = sorted(set(optimize) - allowed)
    if unknown:
        raise KidoError(f"{path}: unknown optimize option {unknown[0]!r} (options: {', '.join(sorted(allowed))})")
    stderr = io.StringIO()
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(stderr):
            command(scene=Path(path), out=Path(out_dir), **{**own, **optimize})
    except typer.Exit as exit_:
        lines = stderr.getvalue().strip().splitlines() or [f"kido optimize exited with status {exit_.exit_code}"]
        raise KidoError(lines[-1]) from None
    return sorted(p for p in Path(out_dir).rglob("*") if p.is_file())
