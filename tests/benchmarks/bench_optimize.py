"""Benchmark of ``kido optimize``'s two questions on the bundled office (docs/optimize.md has the numbers).

* ``step``: one forward evaluation and one backward pass of the optimiser's model, in one launch per kernel and
  in the default CPU chunks, with the recorded paths' shadow rays traced inside the Tape (as before) and recorded
  once per evaluation outside it (the default) (wall and CPU time).
* ``layout``: six comets packed into one corner (examples/optimize_office.py's start) to a layout whose fresh
  verification (32 × 32 grids, kido simulate's stop rule and seed 0, as ``kido optimize --resolution 32``;
  ``--verify-samples 256``: the example's fixed 256 samples per point) passes on the task areas: wall and CPU
  time, steps, evaluations, backward passes, the time of the last verification run.
* ``cli``: the same start through ``kido optimize start.gltf --task 34.2`` with every default (3 starts, the
  scene's own 128 × 128 grids, kido simulate's stop rule, the start verified too): what a user runs.
* ``catalogue``: the office's luminaires replaced by the cheapest compliant choice among three products
  (the office's comet, and two linear luminaires of tests/data/photometry/real) with ``--objective power``:
  per product the counts tried and why each failed, the chosen product, count, installed W and W in use.

Run: ``python tests/benchmarks/bench_optimize.py [step|layout|cli|catalogue|all] [--device cpu|cuda] [--fine]
[--verify-samples N] [--starts N] [--batch yes|no] [--vary position,dimming] [--shadows recorded|traced]
[--quick]`` (``--fine``: the optimiser's grids as before, 16 × 16 on every surface; ``--verify-samples N``: N
samples per point instead of the stop rule; ``--starts``, ``--batch``: the layout case from N starts, in lockstep
or one by one; ``--vary``: what the layout case may change (positions alone cannot light the office's ceiling at
its flux; with dimming the room can comply); ``--shadows
traced``: the backward pass replays the recorded paths' shadow rays, as before; ``--quick``: tiny grids and few
samples, a smoke run). Prints one line per result and the machine's load average.
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "examples"))

from optimize_office import office  # noqa: E402  (the example's clustered start)

from kido_warp.errors import KidoError  # noqa: E402
from kido_warp.optimize import coarsened, optimise, warp_grad  # noqa: E402
from kido_warp.optimize.catalogue import load_catalogue  # noqa: E402
from kido_warp.optimize.search import search_catalogue  # noqa: E402
from kido_warp.optimize.solve import AVERAGE_RESOLUTION  # noqa: E402

TASK = "34.2"
PRODUCTS = (REPO / "scenes" / "office" / "comet.ies",
            REPO / "tests" / "data" / "photometry" / "real" / "luxpy_test_lid_file_lm63_1995.ies",
            REPO / "tests" / "data" / "photometry" / "real" / "vincentb_sample02_isym2.ldt")
"""The office's comet (16,074 lm, 314 W), a 2 m linear luminaire (5,281 lm, 43.5 W) and a 1.2 m one
(2,117 lm, 22.3 W)."""


def load() -> str:
    return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def bench_layout(device: str, quick: bool, fine: bool, verify_samples: int | None, starts: int,
                 batch: bool | None, vary: tuple[str, ...] = ("position",)) -> None:
    grid = (8, 8) if quick else (32, 32)
    scene = coarsened(office(6), grid)
    begin, cpu = time.perf_counter(), time.process_time()
    solution = optimise(scene, TASK, starts=starts, max_steps=5 if quick else 150, throw=False, device=device,
                        verify_samples=verify_samples, resolution=(8, 8) if quick else (16, 16),
                        average_resolution=None if fine else AVERAGE_RESOLUTION, batch_starts=batch, vary=vary)
    total, cpu = time.perf_counter() - begin, time.process_time() - cpu
    s, v = solution.stats, solution.verification
    grids = "16×16 everywhere" if fine else f"average-only surfaces {AVERAGE_RESOLUTION[0]}×{AVERAGE_RESOLUTION[1]}"
    samples = "kido simulate's rule" if verify_samples is None else f"{verify_samples} samples"
    how = {True: "in lockstep", False: "one by one", None: "optimise's default order"}[batch]
    mode = ("" if starts == 1 else f", {starts} starts {how}") + (
        "; shadow rays replayed" if warp_grad.MAX_VISIBILITY_BYTES == 0 else "")
    print(f"layout ({grids}; verification {samples}{mode}; varied: {', '.join(vary)}): office, 6 comets from one "
          f"corner, {device}: {total:.1f} s "
          f"({cpu:.1f} s CPU) to desks {v.workspace_verdict} (room {v.verdict}); {s['total_steps']} steps, "
          f"{s['evaluations']} evaluations, {s['backward_passes']} backward passes, {s['rounds']} round(s), last "
          f"verification {v.result.time_s:.1f} s ({v.result.samples} samples); {load()}")


def bench_cli(device: str, quick: bool) -> None:
    """``kido optimize start.gltf --task 34.2`` with every other option at its default (3 starts, at most 100 steps
    each, the scene's own grids, verification by kido simulate's rule, and the start layout verified too): what a
    user runs, in a fresh process (imports and the kernel cache's loads included)."""
    import json
    import shutil
    import subprocess
    import tempfile

    from kido_warp.scene.export import save_gltf

    with tempfile.TemporaryDirectory() as folder:
        start, out = Path(folder) / "start.gltf", Path(folder) / "out"
        save_gltf(coarsened(office(6), (8, 8)) if quick else office(6), start)
        command = [shutil.which("kido") or "kido", "optimize", str(start), "--task", TASK, "--out", str(out),
                   "--device", device, *(["--max-steps", "5", "--starts", "1"] if quick else [])]
        begin = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True)
        wall = time.perf_counter() - begin
        report = json.loads((out / "report.json").read_text())
    after, before = report["after"], report["before"]
    print(f"cli: kido optimize start.gltf --task {TASK} --device {device} (6 comets from one corner, defaults): "
          f"{wall:.1f} s wall, of it the optimiser {report['optimiser_time_s']:.1f} s (its verification "
          f"{after['time_s']:.1f} s, {after['samples']} samples) and the start's verification "
          f"{before['time_s']:.1f} s ({before['samples']} samples); "
          f"{len(report['starts'])} starts, {report['total_steps']} steps, {report['evaluations']} evaluations, "
          f"{report['backward_passes']} backward passes; desks {after['workspace_verdict']} (room {after['verdict']}); "
          f"{load()}")


def bench_step(device: str, quick: bool) -> None:
    """One forward evaluation and one backward pass of the optimiser's model (the office with six comets on the
    optimiser's grids, 8 recorded paths) in one launch per kernel and in the default chunks (CPU: one per core)."""
    import numpy as np

    from kido_warp.optimize.params import Layout
    from kido_warp.optimize.solve import OPTIMISER_RESOLUTION
    from kido_warp.optimize.warp_grad import MAX_VISIBILITY_BYTES, IlluminanceModel

    scene = coarsened(office(6), (8, 8) if quick else OPTIMISER_RESOLUTION, AVERAGE_RESOLUTION)
    layout = Layout.of(scene)
    repeats = 2 if quick else 7
    rng = np.random.default_rng(0)
    for chunks, shadows in itertools.product((1, None), ("traced", "recorded")):
        cap = 0 if shadows == "traced" else MAX_VISIBILITY_BYTES
        model = IlluminanceModel(scene, device=device, chunks=chunks, visibility_bytes=cap)
        cotangent = rng.uniform(0.5, 1.5, model.point_count)
        forward, backward = [], []  # (wall, CPU of every thread) [s]
        for k in range(repeats + 1):  # the first call compiles or loads the kernels
            moved = (layout.position + 1e-3 * (k + 1), layout.rotation, layout.dimming)
            t0, c0 = time.perf_counter(), time.process_time()
            model.forward(*moved)
            t1, c1 = time.perf_counter(), time.process_time()
            model.vjp(moved, cotangent)
            t2, c2 = time.perf_counter(), time.process_time()
            if k:
                forward.append((t1 - t0, c1 - c0))
                backward.append((t2 - t1, c2 - c1))
        f, b = np.median(forward, axis=0) * 1e3, np.median(backward, axis=0) * 1e3
        print(f"step: {model.point_count} points, {model.chunks} chunk(s), shadow rays {shadows} "
              f"({model.visibility_nbytes / 2**20:.2f} MiB), {device}: forward {f[0]:.0f} ms "
              f"({f[1]:.0f} ms CPU), backward {b[0]:.0f} ms ({b[1]:.0f} ms CPU) (medians of {repeats}); {load()}",
              flush=True)


def bench_catalogue(device: str, quick: bool, verify_samples: int | None, grid: int, max_steps: int,
                    products: int) -> None:
    import tempfile

    grid, samples = ((8, 8), 16) if quick else ((grid, grid), verify_samples)
    scene = coarsened(office(3), grid)
    with tempfile.TemporaryDirectory() as folder:
        for path in PRODUCTS[:products]:
            (Path(folder) / path.name).write_bytes(path.read_bytes())
        products = load_catalogue(folder)
        begin = time.perf_counter()

        def trial(product, t) -> None:
            power = "" if t.power_W is None else f", {t.power_W:.1f} W in use of {t.installed_W:.1f} W"
            print(f"  {product.name} × {t.count}: {'complies' if t.compliant else 'fails: ' + str(t.reason)}{power}, "
                  f"{t.time_s:.1f} s", flush=True)

        try:
            result = search_catalogue(scene, TASK, products, objective="power", device=device,
                                      verify_samples=samples, max_steps=5 if quick else max_steps,
                                      resolution=(8, 8) if quick else (16, 16), counts=(2, 3) if quick else None,
                                      on_trial=trial)
        except KidoError as error:  # nothing complied: the search's answer
            print(f"catalogue: {error}; {time.perf_counter() - begin:.1f} s; {load()}")
            return
    t = result.trial
    print(f"catalogue: office, {len(products)} products, --objective power, {device}, verification grids "
          f"{grid[0]}×{grid[1]}, at most {max_steps} steps per count: "
          f"{time.perf_counter() - begin:.1f} s; chosen {result.count} × {result.product.name}, "
          f"{t.power_W:.1f} W in use of {t.installed_W:.1f} W installed; {load()}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("case", nargs="?", default="all", choices=("step", "layout", "cli", "catalogue", "all"))
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--fine", action="store_true", help="layout: every surface on 16×16 (before 12×8)")
    parser.add_argument("--verify-samples", type=int, default=0,
                        help="samples per point of the verification runs; 0 (default): kido simulate's stop rule, "
                             "as kido optimize (the example's setting: 256)")
    parser.add_argument("--starts", type=int, default=1, help="layout: start layouts (kido optimize's default: 3)")
    parser.add_argument("--vary", default="position",
                        help="layout: what may change (kido optimize --vary; position,dimming: a compliant room)")
    parser.add_argument("--batch", choices=("yes", "no"), default=None,
                        help="layout: starts in lockstep (yes) or one by one (no); default: optimise's")
    parser.add_argument("--grid", type=int, default=32, help="catalogue: verification grid per surface (N × N)")
    parser.add_argument("--max-steps", type=int, default=150, help="catalogue: most solver steps per count")
    parser.add_argument("--products", type=int, default=len(PRODUCTS), help="catalogue: the first K products")
    parser.add_argument("--shadows", choices=("recorded", "traced"), default="recorded",
                        help="layout, cli, catalogue: the recorded paths' shadow rays recorded by the forward "
                             "evaluation (default) or replayed by the backward pass (as before)")
    args = parser.parse_args()
    if args.shadows == "traced":
        warp_grad.MAX_VISIBILITY_BYTES = 0
    verify_samples = (16 if args.quick else args.verify_samples) or None
    print(load())
    if args.case in ("step", "all"):
        bench_step(args.device, args.quick)
    if args.case in ("layout", "all"):
        bench_layout(args.device, args.quick, args.fine, verify_samples, args.starts,
                     None if args.batch is None else args.batch == "yes", tuple(args.vary.split(",")))
    if args.case in ("cli", "all"):
        bench_cli(args.device, args.quick)
    if args.case in ("catalogue", "all"):
        bench_catalogue(args.device, args.quick, verify_samples, args.grid, args.max_steps, args.products)


if __name__ == "__main__":
    main()
