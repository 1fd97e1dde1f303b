"""Benchmark of ``kido optimize``'s two questions on the bundled office (docs/optimize.md has the numbers).

* ``layout``: six comets packed into one corner (examples/optimize_office.py's start) to a layout whose fresh
  verification (32 × 32 grids, 256 samples per point, kido simulate's seed 0) passes on the task areas: wall
  time, steps, evaluations, backward passes, the time of the verification runs.
* ``catalogue``: the office's luminaires replaced by the cheapest compliant choice among three products
  (the office's comet, and two linear luminaires of tests/data/photometry/real) with ``--objective power``:
  per product the counts tried and why each failed, the chosen product, count, installed W and W in use.

Run: ``python tests/benchmarks/bench_optimize.py [layout|catalogue|all] [--device cpu|cuda] [--fine]
[--verify-samples N] [--quick]`` (``--fine``: the optimiser's grids as before, 16 × 16 on every surface;
``--verify-samples 0``: kido simulate's stop rule instead of 256 samples; ``--quick``: tiny grids and few samples,
a smoke run). Prints one line per result and the machine's load average.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "examples"))

from optimize_office import office  # noqa: E402  (the example's clustered start)

from kido_warp.errors import KidoError  # noqa: E402
from kido_warp.optimize import coarsened, optimise  # noqa: E402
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


def bench_layout(device: str, quick: bool, fine: bool, verify_samples: int | None) -> None:
    grid = (8, 8) if quick else (32, 32)
    scene = coarsened(office(6), grid)
    begin = time.perf_counter()
    solution = optimise(scene, TASK, starts=1, max_steps=5 if quick else 150, throw=False, device=device,
                        verify_samples=verify_samples, resolution=(8, 8) if quick else (16, 16),
                        average_resolution=None if fine else AVERAGE_RESOLUTION)
    total = time.perf_counter() - begin
    s, v = solution.stats, solution.verification
    grids = "16×16 everywhere" if fine else f"average-only surfaces {AVERAGE_RESOLUTION[0]}×{AVERAGE_RESOLUTION[1]}"
    samples = "kido simulate's rule" if verify_samples is None else f"{verify_samples} samples"
    print(f"layout ({grids}; verification {samples}): office, 6 comets from one corner, {device}: {total:.1f} s to "
          f"desks {v.workspace_verdict} "
          f"(room {v.verdict}); {s['total_steps']} steps, {s['evaluations']} evaluations, "
          f"{s['backward_passes']} backward passes, {s['rounds']} round(s), last verification "
          f"{v.result.time_s:.1f} s; {load()}")


def bench_step(device: str, quick: bool) -> None:
    """One forward evaluation and one backward pass of the optimiser's model (the office with six comets on the
    optimiser's grids, 8 recorded paths) in one launch per kernel and in the default chunks (CPU: one per core)."""
    import numpy as np

    from kido_warp.optimize.params import Layout
    from kido_warp.optimize.solve import OPTIMISER_RESOLUTION
    from kido_warp.optimize.warp_grad import IlluminanceModel

    scene = coarsened(office(6), (8, 8) if quick else OPTIMISER_RESOLUTION, AVERAGE_RESOLUTION)
    layout = Layout.of(scene)
    repeats = 2 if quick else 7
    rng = np.random.default_rng(0)
    for chunks in (1, None):
        model = IlluminanceModel(scene, device=device, chunks=chunks)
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
        print(f"step: {model.point_count} points, {model.chunks} chunk(s), {device}: forward {f[0]:.0f} ms "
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
    parser.add_argument("case", nargs="?", default="all", choices=("step", "layout", "catalogue", "all"))
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--fine", action="store_true", help="layout: every surface on 16×16 (before 12×8)")
    parser.add_argument("--verify-samples", type=int, default=256, help="0: kido simulate's stop rule")
    parser.add_argument("--grid", type=int, default=32, help="catalogue: verification grid per surface (N × N)")
    parser.add_argument("--max-steps", type=int, default=150, help="catalogue: most solver steps per count")
    parser.add_argument("--products", type=int, default=len(PRODUCTS), help="catalogue: the first K products")
    args = parser.parse_args()
    verify_samples = (16 if args.quick else args.verify_samples) or None
    print(load())
    if args.case in ("step", "all"):
        bench_step(args.device, args.quick)
    if args.case in ("layout", "all"):
        bench_layout(args.device, args.quick, args.fine, verify_samples)
    if args.case in ("catalogue", "all"):
        bench_catalogue(args.device, args.quick, verify_samples, args.grid, args.max_steps, args.products)


if __name__ == "__main__":
    main()
