"""Benchmark of the planner's report (report.pdf): reading a results folder and rendering the PDF, per page kind.

Usage::

    python tests/benchmarks/bench_report.py [--scene PATH] [--repeat N] [--profile]

Runs ``kido simulate --bounces 0 --report`` on the scene once (default: the bundled office), then times, as the
median of N repeats: ``read_run`` (what ``kido report DIR`` reads: results.json, the surface CSVs, the scene),
``report_pdf`` as a whole as ``kido report DIR`` makes it (drawing each plan itself; ``kido simulate --report``
gives it the PNGs' plans instead: ``bench_outputs.py`` times that), and each page kind drawn and written on its
own. ``--profile`` prints cProfile's top 10 (cumulative) of one ``report_pdf``.

Measured (docs/report.md, "Time"), 2-core CPU container, the office with its derived bands (21 surfaces, 25 pages),
load average 3.8, with the plans drawn as vectors (dd567f1): report_pdf 4.9 s wall, 4.7 s CPU (of which the 21
surface pages 3.1 s); read_run 0.25 s.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import matplotlib
from matplotlib.backends.backend_pdf import PdfPages
from matplotlib.figure import Figure


def _median_s(function: Callable[[], object], repeat: int) -> tuple[float, float]:
    """Median wall time and median CPU time of this process [s]: the rendering is single-threaded, so on a
    loaded machine the CPU time is the better estimate of the wall time on a quiet one."""
    wall, cpu = [], []
    for _ in range(repeat):
        start, start_cpu = time.perf_counter(), time.process_time()
        function()
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return statistics.median(wall), statistics.median(cpu)


def _written(pages: Callable[[], list[Figure]]) -> Callable[[], None]:
    def write() -> None:
        with matplotlib.rc_context({"pdf.fonttype": 3}), PdfPages(io.BytesIO()) as pdf:
            for figure in pages():
                pdf.savefig(figure)
    return write


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", type=Path, default=None, help="glTF scene (default: the bundled office)")
    parser.add_argument("--repeat", type=int, default=5, help="timed runs per step (median reported)")
    parser.add_argument("--profile", action="store_true", help="print cProfile's top 10 of one report_pdf")
    args = parser.parse_args()

    import datetime

    from kido_warp import __version__
    from kido_warp.evaluation.labels import surface_labels
    from kido_warp.jobs import SimulateOptions, simulate_scene
    from kido_warp.report import read_run, report_pdf
    from kido_warp.report.pages import compliance_pages, cover_page, plan_page, schedule_page, surface_page
    from kido_warp.scenes import scene_path

    scene = args.scene or scene_path("office")
    out = Path(tempfile.mkdtemp(prefix="kido-bench-report-")) / "out"
    simulate_scene(scene, out, SimulateOptions(bounces=0, report=True))
    record = read_run(out, __version__)
    labels = surface_labels(record.scene.surfaces)
    today = datetime.date.today()
    steps: dict[str, Callable[[], object]] = {
        "read_run (kido report's input)": lambda: read_run(out, __version__),
        "report_pdf (all pages)": lambda: report_pdf(record, __version__),
        "  cover": _written(lambda: [cover_page(record, __version__, today)]),
        "  room plan": _written(lambda: [plan_page(record)]),
        "  schedule": _written(lambda: [schedule_page(record)]),
        f"  {len(labels)} surface pages": _written(lambda: [surface_page(record, k, label)
                                                            for k, label in enumerate(labels)]),
        "  compliance": _written(lambda: compliance_pages(record)),
    }
    print(f"{scene}: {len(labels)} surfaces, {record.scene.point_count} points; median of {args.repeat}; "
          f"load average {os.getloadavg()[0]:.1f}")
    print(f"{'':32s} {'wall':>8s} {'CPU':>8s}")
    for name, step in steps.items():
        wall, cpu = _median_s(step, args.repeat)
        print(f"{name:32s} {wall:7.3f}s {cpu:7.3f}s")
    if args.profile:
        profile = cProfile.Profile()
        profile.runcall(report_pdf, record, __version__)
        pstats.Stats(profile).sort_stats("cumulative").print_stats(10)


if __name__ == "__main__":
    main()
