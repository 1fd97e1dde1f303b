"""Result files: ``results.json``, ``surfaces/<name>.csv``, a false-colour PNG per surface, ``overview.png``.

Layout of an output folder (docs/conventions.md)::

    DIR/results.json            run settings, timings, effects, room verdict, per-surface statistics
    DIR/overview.png            all surfaces and the compliance table
    DIR/surfaces/<name>.csv     i,j,x,y,z,nx,ny,nz,E_lux,stderr_lux; one row per point, world coordinates [m]
    DIR/surfaces/<name>.png     false-colour plan in room coordinates (docs/outputs.md)
    DIR/report.pdf              with --report: the planner's report (docs/report.md), its plans those of the PNGs
    DIR/.kido-output            marker: DIR is a kido output folder (:mod:`kido_warp.output_set`)

All files are made in memory first, then the whole set replaces DIR at once (:func:`kido_warp.output_set.
replace_folder`): DIR is either the previous set or wholly the new one, also after an interrupt; files of the
previous set that the new one lacks (other surfaces) do not survive. Where forking is safe the PNGs are drawn in
worker processes while this one formats the CSVs and makes the report from the plans as they come
(:func:`png_renderer`); each plan is drawn once, for its PNG and the report's page.
"""

from __future__ import annotations

import gc
import json
import multiprocessing
import os
import re
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from kido_warp.evaluation.colour_rendering import ColourRendering
from kido_warp.evaluation.energy import Energy
from kido_warp.evaluation.evaluation import Evaluation, SurfaceEvaluation
from kido_warp.evaluation.glare import Glare
from kido_warp.evaluation.labels import surface_labels
from kido_warp.evaluation.plots import PlanPicture, overview_figure, png_bytes, render_surface
from kido_warp.evaluation.summary import room_verdict
from kido_warp.evaluation.verdict import COVERAGE_K, compliant
from kido_warp.output_set import replace_folder
from kido_warp.result import SimulationResult
from kido_warp.scene.model import Scene

RESULTS_FILE = "results.json"
REPORT_FILE = "report.pdf"
"""The planner's report (``--report``; :mod:`kido_warp.report`)."""
OVERVIEW_FILE = "overview.png"
SURFACES_DIR = "surfaces"
CSV_HEADER = "i,j,x,y,z,nx,ny,nz,E_lux,stderr_lux"
MAX_PNG_WORKERS = 4
"""Most processes drawing PNGs at once."""
IDLE_POOL_THREADS = ("kido-cpu",)
"""Name prefixes of threads that may run while PNG workers are forked: kido's CPU launch pool
(``kido_warp.light``), whose threads wait idle once the simulation is done."""
MIN_PARALLEL_PNGS = 4
"""Fewer PNGs than this are drawn in the calling process (starting workers costs more)."""
_CSV_FIELDS = ("%d", "%d") + ("%.6f",) * 6 + ("%.7g",) * 2  # µm, 1e-6 of a normal, 7 digits of lux


def surface_csv(s: SurfaceEvaluation) -> str:
    """The CSV text of one surface: header :data:`CSV_HEADER`, one row per point in the surface's point order
    (row i * nv + j of a full grid; a partial surface's cells, ``MeasuringSurface.grid_ij``)."""
    i, j = s.surface.grid_ij
    table = np.column_stack([i, j, s.surface.points, s.surface.normals, s.E_lux, s.stderr_lux])
    # One formatting operation for the whole table (CPython's printf in C): 3x faster than np.savetxt's per row.
    # A column whose every value has the same bits (a plane's normal, a floor's height) is formatted once, into
    # the row itself: a quarter less formatting for the office, the same text.
    if not len(table):
        return f"{CSV_HEADER}\n"
    same = (table.view(np.int64) == table[:1].view(np.int64)).all(axis=0)
    row = ",".join(field % table[0, k] if same[k] else field for k, field in enumerate(_CSV_FIELDS)) + "\n"
    return f"{CSV_HEADER}\n" + (row * len(table)) % tuple(table[:, ~same].ravel().tolist())


def file_stems(evaluation: Evaluation) -> list[str]:
    """File name (without suffix) of each surface: its name with characters unsafe in file names replaced by
    "_", made unique (case-insensitively) by a numeric suffix."""
    stems: list[str] = []
    taken: set[str] = set()
    for s in evaluation.surfaces:
        base = re.sub(r"[^A-Za-z0-9._-]", "_", s.surface.name).lstrip(".") or "surface"
        stem, n = base, 2
        while stem.lower() in taken:
            stem, n = f"{base}_{n}", n + 1
        taken.add(stem.lower())
        stems.append(stem)
    return stems


def results_document(evaluation: Evaluation, result: SimulationResult, *, scene: str, load_s: float,
                     settings: Mapping[str, Any] | None = None, glare: Sequence[Glare] = (),
                     energy: Energy | None = None, colour_rendering: Sequence[ColourRendering] = (),
                     warnings: Sequence[str] = ()) -> dict[str, Any]:
    """The content of ``results.json`` (docs/conventions.md's schema plus further fields).

    Args:
        evaluation: The evaluated surfaces.
        result: The simulation result (samples, bounces, seed, device, timings, effects).
        scene: The scene file as given.
        load_s: Wall time of loading the scene [s].
        settings: Further run settings to record under ``"settings"`` (e.g. target error, time limit).
        glare: The UGR at each observer.
        energy: Installed power and efficacy (None: not computed).
        colour_rendering: The R_a check of each luminaire product.
        warnings: The scene's sanity findings, one line each.
    """
    stems = file_stems(evaluation)
    document: dict[str, Any] = {
        "scene": scene,
        "device": result.device,
        "samples": int(result.samples),
        "bounces": int(result.bounces),
        "seed": int(result.seed),
        "time_s": float(result.time_s),
        "load_s": float(load_s),
        "compile_s": float(result.compile_s),
        "effects": {key: bool(value) for key, value in result.effects.items()},
        "coverage_k": COVERAGE_K,
        "verdict": room_verdict(evaluation, glare),
        "compliant": compliant(room_verdict(evaluation, glare)),
        "surfaces_verdict": evaluation.verdict,
        "surfaces": [_surface_entry(s, stem) for s, stem in zip(evaluation.surfaces, stems, strict=True)],
        "glare": [g.document() for g in glare],
        "energy": energy.document() if energy is not None else None,
        "colour_rendering": [c.document() for c in colour_rendering],
        "warnings": list(warnings),
    }
    if settings:
        document["settings"] = dict(settings)
    return document


def _surface_entry(s: SurfaceEvaluation, stem: str) -> dict[str, Any]:
    m, r = s.metrics, s.requirement
    return {
        "name": s.surface.name,
        "shape": s.surface.shape,
        "type": s.surface.type,
        "resolution": [int(n) for n in s.surface.resolution],
        "E_avg": m.E_avg,
        "E_min": m.E_min,
        "E_max": m.E_max,
        "U_o": m.U_o,
        "stderr_avg": m.stderr_avg,
        "stderr_min": m.stderr_min,
        "stderr_max": m.stderr_max,
        "stderr_U_o": m.stderr_U_o,
        "task": r.ref if r else None,
        "compliant": s.compliant,
        "verdict": s.verdict,
        "checks": [c.document() for c in s.checks],
        "csv": f"{SURFACES_DIR}/{stem}.csv",
        "png": f"{SURFACES_DIR}/{stem}.png",
    }


ReportMaker = Callable[[Iterator[PlanPicture | None]], bytes]
"""Makes :data:`REPORT_FILE` from the surfaces' plans, taken in the evaluation's order as they are drawn (e.g.
``lambda plans: kido_warp.report.report_pdf(record, version, plans=plans)``)."""


def output_files(evaluation: Evaluation, document: Mapping[str, Any], *, plots: bool = True,
                 title: str = "", glare: Sequence[Glare] = (), model: Scene | None = None,
                 report: ReportMaker | None = None) -> dict[str, bytes]:
    """Every output file's content keyed by its path relative to the output folder, ``results.json`` last;
    ``model`` (the scene) gives the plans their luminaire symbols. With ``report``, :data:`REPORT_FILE` too (just
    before ``results.json``), made from the very plans of the PNGs (drawn once for both) while the workers draw
    the rest (:func:`png_renderer`)."""
    labels = tuple(surface_labels([s.surface for s in evaluation.surfaces]))
    pngs = PngJob(evaluation, tuple(entry["png"] for entry in document["surfaces"]), labels, title, tuple(glare),
                  model, pictures=report is not None)
    with png_renderer(pngs if plots else None) as rendered:
        csvs = {entry["csv"]: surface_csv(s).encode() for s, entry in zip(evaluation.surfaces, document["surfaces"],
                                                                           strict=True)}
        pdf = report(rendered.plans(len(evaluation.surfaces))) if report is not None else None
        images = rendered.files()
    files: dict[str, bytes] = {}
    for entry in document["surfaces"]:
        files[entry["csv"]] = csvs[entry["csv"]]
        if plots:
            files[entry["png"]] = images[entry["png"]]
    if plots:
        files[OVERVIEW_FILE] = images[OVERVIEW_FILE]
    if pdf is not None:
        files[REPORT_FILE] = pdf
    # allow_nan=False: a NaN would make invalid JSON; the metrics never produce one, this keeps it so.
    files[RESULTS_FILE] = (json.dumps(document, indent=2, allow_nan=False) + "\n").encode()
    return files


@dataclass(frozen=True)
class PngJob:
    """The PNGs of a run: the overview sheet and one plan per surface (``paths`` and ``labels``, in the
    evaluation's order), with ``pictures`` also the plans' pictures for the report."""

    evaluation: Evaluation
    paths: tuple[str, ...]
    labels: tuple[str, ...]
    title: str
    glare: tuple[Glare, ...]
    model: Scene | None
    pictures: bool = False

    def __len__(self) -> int:
        return len(self.paths) + 1

    def render(self, index: int) -> tuple[str, PlanPicture]:
        """Drawing ``index`` and its path: surface ``index`` (the report waits for them in order), the overview
        last (drawn while the report is finished)."""
        if index == len(self.paths):
            figure = overview_figure(self.evaluation, self.title, self.glare, self.model)
            return OVERVIEW_FILE, PlanPicture(png_bytes(figure), None, figure.dpi)
        s, label = self.evaluation.surfaces[index], self.labels[index]
        return self.paths[index], render_surface(s, self.model, label=label, picture=self.pictures)


class Rendered:
    """The drawings of a :class:`PngJob` (None: none), each drawn when first asked for, or by ``drawn(index)``
    (e.g. the result of a worker process)."""

    def __init__(self, job: PngJob | None, drawn: Callable[[int], tuple[str, PlanPicture]] | None = None) -> None:
        self._job = job
        self._drawn = drawn or (job.render if job is not None else None)
        self._done: dict[int, tuple[str, PlanPicture]] = {}

    def _get(self, index: int) -> tuple[str, PlanPicture]:
        if index not in self._done:
            assert self._drawn is not None
            self._done[index] = self._drawn(index)
        return self._done[index]

    def plans(self, count: int) -> Iterator[PlanPicture | None]:
        """The plans of the ``count`` surfaces in order, each as soon as it is drawn (None each without a job)."""
        for k in range(count):
            yield self._get(k)[1] if self._job is not None else None

    def files(self) -> dict[str, bytes]:
        """Every PNG by its path (none without a job)."""
        if self._job is None:
            return {}
        return {path: plan.png for path, plan in (self._get(k) for k in range(len(self._job)))}


_JOB: PngJob | None = None
"""The job a forked worker renders from (inherited from the parent: nothing is pickled but the results)."""


def _render(index: int) -> tuple[str, PlanPicture]:
    assert _JOB is not None
    return _JOB.render(index)


def _ignore_interrupts() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's: it ends the workers itself


def png_workers(count: int) -> int:
    """How many processes draw ``count`` PNGs: the usable cores (at most :data:`MAX_PNG_WORKERS`), but 0 (draw
    in this process) where a fork is not known to be safe: not Linux, or threads running other than kido's own
    idle CPU pool (:data:`IDLE_POOL_THREADS`; a forked child would inherit the locks another thread holds), or
    JAX imported (its threads are native, invisible to ``threading``; JAX warns that a fork may deadlock), or too
    few PNGs to pay for the processes."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
    others = [t for t in threading.enumerate() if t is not threading.main_thread()]
    if (cores < 2 or count < MIN_PARALLEL_PNGS or sys.platform != "linux"
            or threading.current_thread() is not threading.main_thread() or "jax" in sys.modules
            or not all(t.name.startswith(IDLE_POOL_THREADS) for t in others)):
        return 0
    return min(cores, MAX_PNG_WORKERS)


@contextmanager
def png_renderer(job: PngJob | None) -> Iterator[Rendered]:
    """Start drawing ``job``'s PNGs (None: none) in forked worker processes (:func:`png_workers`), in the job's
    order, while the caller does other work with the :class:`Rendered` yielded, which waits for each as it is
    asked for. Without workers each is drawn when first asked for. Leaving the block (also by Ctrl-C) ends the
    workers."""
    global _JOB
    workers = png_workers(len(job)) if job is not None else 0
    if not workers:
        yield Rendered(job)
        return
    _JOB = job
    gc.freeze()  # the workers' garbage collections skip what they inherit: no copy-on-write of all its pages
    try:
        with multiprocessing.get_context("fork").Pool(workers, initializer=_ignore_interrupts) as pool:
            gc.unfreeze()  # here, once they are forked
            pending = [pool.apply_async(_render, (k,)) for k in range(len(job))]  # queued in order
            yield Rendered(job, lambda k: pending[k].get())
    finally:
        gc.unfreeze()
        _JOB = None


def write_results(out_dir: str | PathLike[str], evaluation: Evaluation, result: SimulationResult, *, scene: str,
                  load_s: float = 0.0, settings: Mapping[str, Any] | None = None, plots: bool = True,
                  glare: Sequence[Glare] = (), energy: Energy | None = None, warnings: Sequence[str] = (),
                  model: Scene | None = None) -> list[Path]:
    """Write the whole output set of a run into ``out_dir`` (module docstring), all or nothing; ``glare``,
    ``energy`` and ``warnings`` as for :func:`results_document`, ``model`` as for :func:`output_files`.

    Returns:
        The paths written, ``results.json`` last.

    Raises:
        KidoError: ``out_dir`` is not a kido output folder or cannot be written
            (:func:`kido_warp.output_set.replace_folder`).
    """
    document = results_document(evaluation, result, scene=scene, load_s=load_s, settings=settings, glare=glare,
                                energy=energy, warnings=warnings)
    return replace_folder(out_dir, output_files(evaluation, document, plots=plots, title=scene, glare=glare,
                                                model=model))
