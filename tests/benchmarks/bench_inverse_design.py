"""What a planner would do by hand (issue 17, item 5): the best regular grid of each catalogue product, at the
uniform dimming that just meets the targets, checked against every EN 12464-1 check with the project's own
evaluation; and the optimiser's result on the same catalogue (``kido optimize --catalogue``, ``--optimizer``).

For every product of the catalogue (``inverse_design_catalogue.toml``), ``kido_warp.optimize.grids.best_grids``
screens every nx × nz grid of cell centres over the room (count in the lumen method's range, footprints apart) by
direct light, gives the most promising a short indirect run and the UGR, and reads off the uniform dimming that
just meets every check (its module docstring: steps 1 and 2). Then:

3. **Verification**: the best grids of each product (``--verify``), dimmed to d × (1 + ``VERIFY_MARGIN``),
   written as glTF and run through ``kido simulate``'s own code path (``jobs.simulate_scene``: full grids,
   default stop rule, UGR at the observers); if it fails, the needed dimming is read off that run (same scaling)
   and verified once more, then the next grid is tried.

Power: installed W = N × the product's rated W; in use W = Σ W × dimming (what ``--objective power`` minimises).

Run: ``python tests/benchmarks/bench_inverse_design.py [--scene office openplan_24] [--device cpu]
[--optimizer] [--no-grids] [--objective power|cost] [--max-steps N]``; results and the command/machine they came
from are in docs/inverse_design.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from kido_warp.jobs import SimulateOptions, simulate_scene
from kido_warp.optimize.catalogue import Product, load_catalogue
from kido_warp.optimize.grids import Grid, average_dimming, best_grids, grid_scene, needed_dimming
from kido_warp.optimize.search import TRIM_GAIN, VERIFY_MARGIN
from kido_warp.runtime import init_warp, resolve_device
from kido_warp.scene.export import save_gltf
from kido_warp.scene.gltf import load_scene
from kido_warp.scene.model import Scene

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
CATALOGUE = HERE / "inverse_design_catalogue.toml"
SCENES = {"office": REPO / "scenes/office/office.gltf", "openplan_24": REPO / "scenes/openplan/openplan_24.gltf"}


@dataclass
class Verified:
    """A grid as ``kido simulate`` judged it: the dimming it passed at (None: it failed), why not, wall time."""

    grid: Grid
    dimming: float | None
    reason: str | None
    time_s: float

    def document(self) -> dict:
        g = self.grid
        return {"product": g.product, "nx": g.nx, "nz": g.nz, "count": g.count, "estimated_dimming": g.dimming,
                "dimming": self.dimming, "share": g.share, "installed_W": g.installed_W,
                "power_W": None if self.dimming is None else g.installed_W * self.dimming, "verify_s": self.time_s}


def _span(values: list[float]) -> str:
    """``lo … hi`` of ``values`` to two decimals, "not measured" without any."""
    return f"{min(values):.2f} … {max(values):.2f}" if values else "not measured"


def verify(grid: Grid, scene: Scene, product: Product, device: str, seed: int, folder: Path) -> Verified:
    """Step 3: ``kido simulate``'s run of the grid at its dimming (plus margin); once more at the dimming that
    run says is needed if it failed; a passing grid is then re-dimmed on its run as the catalogue search's answers
    are (``search._Search._redimmed``: the tightest average at limit + 2σ plus ``VERIFY_MARGIN``, verified
    afresh, kept if it passes)."""
    dimming, seconds, reason, passed = min(1.0, grid.dimming * (1 + VERIFY_MARGIN)), 0.0, None, None
    for attempt in range(3):
        path = folder / f"{grid.product}_{grid.nx}x{grid.nz}_{attempt}" / "scene.gltf"
        path.parent.mkdir(parents=True)
        save_gltf(grid_scene(scene, product, grid.nx, grid.nz, dimming), path)
        start = time.perf_counter()
        run = simulate_scene(path, path.parent / "out", SimulateOptions(device=device, seed=seed))
        seconds += time.perf_counter() - start
        compliant = run.evaluation.verdict == "pass" and all(g.verdict == "pass" or g.UGR_L is None for g in run.glare)
        if passed is not None:  # the re-dimmed run: kept if it passes
            return Verified(grid, dimming if compliant else passed, None, seconds)
        if compliant:
            scale = average_dimming(run.evaluation) * (1 + VERIFY_MARGIN)
            if not scale < 1 - TRIM_GAIN:
                return Verified(grid, dimming, None, seconds)
            passed, dimming = dimming, dimming * scale
            continue
        need, reason = needed_dimming(run.evaluation, run.glare)
        if attempt == 1 or need is None or need * dimming * (1 + VERIFY_MARGIN) > 1:
            break
        dimming = min(1.0, need * dimming * (1 + VERIFY_MARGIN))
    return Verified(grid, None, f"verification failed ({reason})", seconds)


def best_grid(scene: Scene, product: Product, args: argparse.Namespace, folder: Path) -> tuple[Verified | None, dict]:
    """The product's best verified grid and the search's counts and times."""
    start = time.perf_counter()
    search = best_grids(scene, product, device=args.device, samples=args.samples, seed=args.seed,
                        resolution=(args.resolution, args.resolution), keep=args.verify)
    winner, verified = None, 0
    for grid in search.best:
        verified += 1
        outcome = verify(grid, scene, product, args.device, args.seed, folder)
        if outcome.dimming is not None:
            winner = outcome
            break
    return winner, {"product": product.name, "grids": search.screened, "estimated": search.estimated,
                    "verified": verified, "search_s": search.time_s, "total_s": time.perf_counter() - start,
                    "shares": search.shares, "failures": search.failures}


def run_optimizer(path: Path, args: argparse.Namespace, out: Path) -> dict | None:
    """``kido optimize SCENE --catalogue CATALOGUE --objective OBJECTIVE``: its choice, power, price and times."""
    command = [sys.executable, "-c", "from kido_warp.cli import main; main()", "optimize", str(path),
               "--catalogue", str(args.catalogue), "--objective", args.objective, "--max-steps", str(args.max_steps),
               "--device", args.device, "--seed", str(args.seed), "--out", str(out)]
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        return {"error": (done.stderr.strip().splitlines() or [f"exit {done.returncode}"])[-1], "time_s": elapsed}
    report = json.loads((out / "report.json").read_text())
    chosen = report.get("catalogue") or {}
    return {"product": chosen.get("chosen"), "count": chosen.get("count"), "installed_W": report.get("installed_W"),
            "power_W": report.get("power_W"), "price": chosen.get("price"), "layout": chosen.get("layout"),
            "start": chosen.get("start"), "verdict": (report.get("after") or {}).get("verdict"),
            "time_s": elapsed, "search_s": chosen.get("time_s")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", nargs="+", default=list(SCENES), choices=list(SCENES))
    parser.add_argument("--catalogue", type=Path, default=CATALOGUE)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--resolution", type=int, default=16, help="coarse grid of the screening runs")
    parser.add_argument("--samples", type=int, default=32, help="indirect paths per point of the short runs")
    parser.add_argument("--verify", type=int, default=3, help="grids per product that may be verified")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--optimizer", action="store_true", help="also run kido optimize --catalogue")
    parser.add_argument("--no-grids", action="store_true", help="skip the grids (with --optimizer: it alone)")
    parser.add_argument("--objective", default="power", choices=("power", "cost"), help="the optimiser's")
    parser.add_argument("--max-steps", type=int, default=100, help="the optimiser's solver steps per count")
    parser.add_argument("--json", type=Path, help="write the results here")
    args = parser.parse_args()
    init_warp()
    args.device = resolve_device(args.device)
    products = load_catalogue(args.catalogue)
    print(f"# {platform.node()} {platform.processor() or platform.machine()}, {os.cpu_count()} cores, device "
          f"{args.device}; load {os.getloadavg()[0]:.2f}; catalogue: {', '.join(p.name for p in products)}")
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.scene:
            scene = load_scene(SCENES[name])
            rows = []
            for product in [] if args.no_grids else products:
                winner, stats = best_grid(scene, product, args, Path(tmp) / name)
                rows.append({"grid": None if winner is None else winner.document(), **stats})
                grid = None if winner is None else winner.document()
                shown = f"none complies ({'; '.join(stats['failures'][:2]) or 'no grid fits'})" if grid is None else (
                    f"{grid['count']} = {grid['nx']}×{grid['nz']}, dimming {grid['dimming']:.3f}, installed "
                    f"{grid['installed_W']:.0f} W, in use {grid['power_W']:.0f} W")
                print(f"{name:12s} {product.name:14s} {shown}; {stats['grids']} grids, {stats['estimated']} "
                      f"estimated, {stats['verified']} verified, {stats['total_s']:.1f} s "
                      f"(indirect share {_span(stats['shares'])})",
                      flush=True)
            entry = {"grids": rows}
            if args.optimizer:
                entry["optimizer"] = run_optimizer(SCENES[name], args, Path(tmp) / f"{name}_optimizer")
                print(f"{name:12s} optimizer: {entry['optimizer']}", flush=True)
            results[name] = entry
            if args.json:  # after every scene: a run cut short keeps what it finished
                args.json.write_text(json.dumps(results, indent=1, default=float))
    print_table(results)


def print_table(results: dict) -> None:
    """One line per scene: the best verified grid of any product against the optimiser's answer."""
    print("| scene | best grid | grid W in use | grids' time | optimiser | optimiser W in use (installed) | ratio | "
          "optimiser's search time | total |")
    print("|---|---|---:|---:|---|---:|---:|---:|---:|")
    for name, entry in results.items():
        grids = [row for row in entry["grids"] if row["grid"] is not None]
        best = min(grids, key=lambda row: row["grid"]["power_W"], default=None)
        grid_text = "—" if best is None else f"{best['grid']['count']} × {best['product']}"
        grid_W = math.nan if best is None else best["grid"]["power_W"]
        grid_s = sum(row["total_s"] for row in entry["grids"])
        opt = entry.get("optimizer") or {}
        opt_W = opt.get("power_W") if opt.get("power_W") is not None else math.nan
        shown = opt.get("error") or (f"{opt['count']} × {opt['product']}" if opt else "—")
        installed, search_s = opt.get("installed_W") or math.nan, opt.get("search_s") or math.nan
        print(f"| {name} | {grid_text} | {grid_W:.1f} | {grid_s:.0f} s | {shown} | {opt_W:.1f} ({installed:.0f}) | "
              f"{opt_W / grid_W:.3f} | {search_s:.0f} s | {opt.get('time_s', math.nan):.0f} s |")


if __name__ == "__main__":
    main()
