"""Benchmark of a run's outputs: the time from the evaluated office to its files, as ``kido simulate --report``
writes them (results.json, the CSVs, a PNG per surface, overview.png and report.pdf).

Usage::

    python tests/benchmarks/bench_outputs.py [--scene NAME_OR_PATH] [--repeat N] [--profile N]

The scene (default: the bundled ``office``: 21 surfaces, its 13 and the 8 derived bands) is simulated direct-only
on the CPU (``kido simulate --bounces 0``'s light: no samples), evaluated and given its glare and energy, as
``kido simulate`` does. Then each kind of output is made alone in this process ``--repeat`` times (the report
twice: drawing its own plans, as ``kido report DIR`` does, and given the plans the PNGs drew) and its best and
median wall times are printed, and the output step of ``kido simulate --report`` as a whole
(:func:`kido_warp.evaluation.outputs.output_files` with the report, the PNG workers and this process sharing the
work, then ``replace_folder`` writing the set) likewise. The CPU column is the least CPU time of one call, the PNG
workers' included (it grows less with the machine's load than the wall time does); "all, one process" is the
output step without workers, for comparison. Finally one output step runs under cProfile in this process alone
(no workers: the profile then shows where the CPU time goes, not the parent waiting) and its top ``--profile``
functions by own time and by cumulative time are printed.

The machine's load is printed beside the numbers (``os.getloadavg``): other work on the cores slows every number,
so compare only runs at a similar load. Not a test: nothing is asserted.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import os
import pstats
import resource
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path


def setup(name: str):
    """The scene, its evaluation, glare, energy and the results document, as ``kido simulate --bounces 0``."""
    from kido_warp.evaluation.energy import energy
    from kido_warp.evaluation.evaluation import evaluate
    from kido_warp.evaluation.outputs import results_document
    from kido_warp.glare import observers_of, simulate_glare
    from kido_warp.scene.gltf import load_scene
    from kido_warp.scenes import scene_path
    from kido_warp.simulation import Simulation

    path = Path(name) if Path(name).suffix else scene_path(name)
    model = load_scene(path)
    simulation = Simulation(model, bounces=0, device="cpu", seed=0)
    result = simulation.run(samples=0)
    evaluation = evaluate(model, result)
    glare = simulate_glare(model, device="cpu", bounces=0, observers=observers_of(model, simulation.device_scene),
                           device_scene=simulation.device_scene)
    document = results_document(evaluation, result, scene=str(path), load_s=0.0, glare=glare, energy=energy(model))
    return path, model, evaluation, glare, document


def cpu_s() -> float:
    """CPU time [s] of this process and its ended children (the PNG workers) so far."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def empty_text_cache() -> None:
    """Empty the PNGs' text cache (:func:`kido_warp.evaluation.canvas.rasterised_text`), as the output step of a
    fresh ``kido simulate`` finds it."""
    from kido_warp.evaluation.canvas import rasterised_text

    rasterised_text.cache_clear()


def timed(fn: Callable[[], object], repeat: int) -> tuple[float, float, float]:
    """Best and median wall time [s] of ``repeat`` calls, and the least CPU time [s] one took (all processes). Each
    call starts with the PNGs' text cache empty (:func:`empty_text_cache`)."""
    times, cpu = [], []
    for _ in range(repeat):
        empty_text_cache()
        start, start_cpu = time.perf_counter(), cpu_s()
        fn()
        times.append(time.perf_counter() - start)
        cpu.append(cpu_s() - start_cpu)
    return min(times), statistics.median(times), min(cpu)


def report_maker(model, evaluation, document):
    """What ``kido simulate --report`` hands :func:`~kido_warp.evaluation.outputs.output_files` to make report.pdf
    (``kido_warp.jobs._report_maker``)."""
    from kido_warp.evaluation.requirements import builtin_requirements
    from kido_warp.jobs import _report_maker

    return _report_maker(document, model, evaluation, builtin_requirements())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="office")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--profile", type=int, default=10)
    args = parser.parse_args()

    import warp as wp

    wp.config.quiet = True
    from kido_warp.evaluation import outputs
    from kido_warp.evaluation.labels import surface_labels
    from kido_warp.evaluation.outputs import output_files, png_workers, surface_csv
    from kido_warp.evaluation.plots import overview_figure, png_bytes, render_surface
    from kido_warp.output_set import replace_folder

    path, model, evaluation, glare, document = setup(args.scene)
    labels = surface_labels([s.surface for s in evaluation.surfaces])
    surfaces = list(zip(evaluation.surfaces, labels, strict=True))
    report = report_maker(model, evaluation, document)
    kinds: dict[str, Callable[[], object]] = {  # each alone, in this process
        "results.json": lambda: json.dumps(document, indent=2, allow_nan=False),
        f"{len(surfaces)} CSVs": lambda: [surface_csv(s) for s, _ in surfaces],
        f"{len(surfaces)} surface PNGs": lambda: [render_surface(s, model, label=label, picture=False)
                                                  for s, label in surfaces],
        "overview.png": lambda: png_bytes(overview_figure(evaluation, str(path), glare, model)),
        "report.pdf, own plans": lambda: report(iter([None] * len(surfaces))),
        "report.pdf, given plans": lambda: report(iter(plans)),
    }
    plans = [render_surface(s, model, label=label) for s, label in surfaces]

    def all_files() -> dict[str, bytes]:  # kido simulate --report's output step (kido_warp.jobs.simulate_scene)
        return output_files(evaluation, document, title=str(path), glare=glare, model=model, report=report)

    for fn in (*kinds.values(), all_files):  # warm: fonts, colour maps, imports
        fn()
    print(f"{args.scene}: {len(surfaces)} surfaces, {sum(s.surface.point_count for s, _ in surfaces)} points; "
          f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; best / median of {args.repeat}")
    print(f"  {'':<24} {'wall best':>9}   {'median':>6}   {'CPU':>6}")
    for name, fn in kinds.items():
        best, median, cpu = timed(fn, args.repeat)
        print(f"  {name:<24} {best:7.3f} s {median:6.3f} s {cpu:6.3f} s")
    with tempfile.TemporaryDirectory() as folder:
        best, median, cpu = timed(lambda: replace_folder(Path(folder) / "out", all_files()), args.repeat)
    print(f"  {'all, written':<24} {best:7.3f} s {median:6.3f} s {cpu:6.3f} s   (in {png_workers(len(surfaces) + 1)}"
          f" worker processes and this one; load average {os.getloadavg()[0]:.2f})")
    profile = cProfile.Profile()
    workers = outputs.png_workers
    outputs.png_workers = lambda count: 0
    try:
        best, median, cpu = timed(all_files, args.repeat)
        print(f"  {'all, one process':<24} {best:7.3f} s {median:6.3f} s {cpu:6.3f} s   (no workers, not written)")
        empty_text_cache()
        profile.runcall(all_files)
    finally:
        outputs.png_workers = workers
    for order in ("tottime", "cumulative"):
        text = io.StringIO()
        pstats.Stats(profile, stream=text).sort_stats(order).print_stats(args.profile)
        print(text.getvalue())


if __name__ == "__main__":
    main()
