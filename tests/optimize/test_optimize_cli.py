"""``kido optimize`` end to end on a small room, and every kind of bad input (exit 2, one line, nothing written)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import run_kido as kido
from optimize_scenes import smooth_photometry

from kido_warp.scene.builder import SceneBuilder
from kido_warp.scene.export import save_gltf
from kido_warp.scene.gltf import load_scene

REQUIREMENTS = """\
[tasks."T1"]
name = "Reachable test task"
E_m_r = 120
E_m_m = 200
U_o = 0.5
E_z = 0
E_m_wall = 0
E_m_ceiling = 0
"""
"""Met by two spread-out lamps over the desk, missed with both in a corner."""
FAST = ["--device", "cpu", "--samples", "2", "--verify-samples", "16", "--bounces", "2", "--opt-resolution", "6",
        "--requirements"]
"""Options of every run here (the requirement file follows): small grids and sample counts, cheap on the CPU."""
HEIGHT = 2.4
VERIFY_SAMPLES = 256
"""Verification samples of the end-to-end run: the desk's U_o is decided by its darkest point, whose standard
error with 16 samples (0.12) straddles the limit; 256 bring it to about 0.03 (the room has 30 points)."""


def room(*, task: str | None = "T1") -> SceneBuilder:
    """A 4 × 2.5 × 3 m room, a desk grid and a wall grid, a tabulated lamp and a point light in one corner."""
    return (SceneBuilder(task=task).add_room((4.0, 2.5, 3.0), floor=0.2, walls=0.5, ceiling=0.7)
            .add_rect_grid("kido_rect_workspace_desk", (0.5, 0.75, 2.5), (3.5, 0.75, 2.5), (0.5, 0.75, 0.5), (6, 4))
            .add_rect_grid("kido_rect_wall_x0", (0.01, 0.5, 2.5), (0.01, 0.5, 0.5), (0.01, 2.0, 2.5), (3, 2))
            .add_luminaire("lamp", smooth_photometry(), (0.4, HEIGHT, 0.4), dimming=0.5)
            .add_point_light("bulb", (0.9, HEIGHT, 0.4), 150.0))


@pytest.fixture(scope="module")
def scenes(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("scenes")
    paths = {"good": folder / "room.gltf", "no_task": folder / "no_task.gltf", "requirements": folder / "t1.toml"}
    save_gltf(room().build(), paths["good"])
    save_gltf(room(task=None).build(), paths["no_task"])
    paths["requirements"].write_text(REQUIREMENTS)
    return paths


def test_optimize_end_to_end(scenes, tmp_path: Path, monkeypatch, capsys) -> None:
    out = tmp_path / "out"
    # 8 recorded paths per point (the default), not FAST's 2: the layout must be judged right, not only quickly
    code, stdout, stderr = kido(monkeypatch, capsys, "optimize", scenes["good"], "--out", out, "--starts", 2,
                                "--max-steps", 60, *FAST, scenes["requirements"], "--verify-samples", VERIFY_SAMPLES,
                                "--samples", 8)
    assert code == 0, stderr
    assert "step" in stderr and "J =" in stderr  # progress per iteration
    assert sorted(p.name for p in out.iterdir()) == [".kido-output", "after.png", "before.png", "lamp.ies",
                                                     "optimized.gltf", "report.json"]
    report = json.loads((out / "report.json").read_text())
    assert report["before"]["workspace_verdict"] == "fail" and report["after"]["workspace_verdict"] == "pass"
    assert report["iterations"] >= 1 and len(report["objective_history"]) == report["iterations"] + 1
    assert report["objective_history"][-1] < report["objective_history"][0]
    assert report["before"]["seed"] == report["after"]["seed"] == report["settings"]["seed"]  # kido simulate's
    assert report["flux_in_use"]["before"] == report["flux_in_use"]["after"] > 0  # dimming did not vary
    optimized = load_scene(out / "optimized.gltf")
    assert [lum.name for lum in optimized.luminaires] == ["lamp", "bulb"]
    positions = np.array([lum.position for lum in optimized.luminaires])
    assert np.all(np.isfinite(positions))
    np.testing.assert_allclose(positions[:, 1], HEIGHT)  # mounting height kept
    assert np.all((positions[:, [0, 2]] > 0) & (positions[:, [0, 2]] < (4.0, 3.0)))  # inside the room
    assert np.linalg.norm(positions[0] - positions[1]) > 1.0  # spread out of the corner
    assert optimized.luminaires[0].photometry is not None and optimized.luminaires[0].ies_path == "lamp.ies"
    after = {s["name"]: s for s in report["after"]["surfaces"]}
    assert after["kido_rect_workspace_desk"]["E_avg"] >= 120 and after["kido_rect_workspace_desk"]["U_o"] >= 0.5
    # The verdict kido optimize reports is the one kido simulate of optimized.gltf gives (same seed and device).
    code, _, stderr = kido(monkeypatch, capsys, "simulate", out / "optimized.gltf", "--out", tmp_path / "sim",
                           "--device", "cpu", "--bounces", 2, "--samples", VERIFY_SAMPLES, "--requirements",
                           scenes["requirements"])
    assert code == 0, stderr
    simulated = json.loads((tmp_path / "sim" / "results.json").read_text())
    assert simulated["verdict"] == report["after"]["verdict"]
    for s in simulated["surfaces"]:
        assert (s["E_avg"], s["U_o"], s["verdict"]) == (after[s["name"]]["E_avg"], after[s["name"]]["U_o"],
                                                         after[s["name"]]["verdict"])


BAD_INPUTS = {
    "vary": (["--vary", "colour"], "--vary takes"),
    "solver": (["--solver", "adam"], "unknown solver 'adam'"),
    "weights": (["--weights", "colour=1"], "--weights takes"),
    "spacing": (["--min-spacing", "50"], "infeasible constraints"),
    "all_fixed": (["--fix", "lamp", "--fix", "bulb"], "no movable luminaire"),
    "unknown_fix": (["--fix", "lampe"], "no luminaire named 'lampe'"),
    "no_weighted_target": (["--weights", "average=0,uniformity=0,wall=0,surrounding=0,background=0"],
                           "sets no (weighted) limit"),
    "unknown_task": (["--task", "99.9"], "unknown EN 12464-1 task reference '99.9'"),
    "tilt": (["--vary", "rotation", "--max-tilt", "100"], "tilt limit"),
    "dimming": (["--vary", "dimming", "--dimming-min", "2"], "dimming range"),
    "steps": (["--max-steps", "0"], "--max-steps must be at least 1"),
}


def assert_rejected(code: int, stderr: str, message: str, out: Path) -> None:
    assert code == 2
    lines = [line for line in stderr.splitlines() if not line.startswith("Warp CUDA warning")]
    assert len(lines) == 1 and message in lines[0], stderr
    assert not out.exists()


def test_a_check_beyond_the_layout_ends_the_rounds_and_is_named(scenes, tmp_path: Path, monkeypatch,
                                                              capsys) -> None:
    """A wall target no placement of these two lamps reaches: one round, and the miss is printed and in
    report.json, with the hint that dimming could add the flux."""
    requirements = tmp_path / "wall.toml"
    requirements.write_text(REQUIREMENTS.replace("E_m_wall = 0", "E_m_wall = 5000"))
    out = tmp_path / "out"
    code, stdout, stderr = kido(monkeypatch, capsys, "optimize", scenes["good"], "--out", out, "--starts", 1,
                                "--max-steps", 20, *FAST, requirements)
    assert code == 0, stderr
    report = json.loads((out / "report.json").read_text())
    assert report["after"]["verdict"] == "fail" and report["rounds"] == 1 and report["margin"] == 0.05
    assert report["miss"].startswith("kido_rect_wall_x0: ")
    assert f"beyond the optimiser as posed: {report['miss']}" in " ".join(stdout.split())
    assert "--vary position,dimming may" in stdout


def test_the_start_is_simulated_with_a_fixed_budget_under_the_stop_rule(scenes, tmp_path: Path, monkeypatch,
                                                                         capsys) -> None:
    """Without --verify-samples the result follows kido simulate's stop rule, the start (only compared) a fixed
    START_SAMPLES: a start far from compliance would keep the rule going to its cap."""
    from kido_warp.cli.optimize import START_SAMPLES

    options = [o for o in FAST if o not in ("--verify-samples", "16")]
    out = tmp_path / "out"
    code, _, stderr = kido(monkeypatch, capsys, "optimize", scenes["good"], "--out", out, "--starts", 1,
                           "--max-steps", 5, *options, scenes["requirements"])
    assert code == 0, stderr
    report = json.loads((out / "report.json").read_text())
    assert report["before"]["samples"] == START_SAMPLES
    assert report["after"]["samples"] != START_SAMPLES  # the stop rule's own count
    assert f"--samples {START_SAMPLES}" in stderr


@pytest.mark.parametrize("case", BAD_INPUTS)
def test_bad_input(case: str, scenes, tmp_path: Path, monkeypatch, capsys) -> None:
    options, message = BAD_INPUTS[case]
    out = tmp_path / "out"
    code, _, stderr = kido(monkeypatch, capsys, "optimize", scenes["good"], "--out", out, *options, *FAST,
                           scenes["requirements"])
    assert_rejected(code, stderr, message, out)


def test_an_output_path_that_is_a_file(scenes, tmp_path: Path, monkeypatch, capsys) -> None:
    out = tmp_path / "taken"
    out.write_text("a file, not a folder")
    code, _, stderr = kido(monkeypatch, capsys, "optimize", scenes["good"], "--out", out, *FAST,
                           scenes["requirements"])
    assert code == 2 and "is not a folder" in stderr and out.read_text() == "a file, not a folder"


def test_a_folder_that_is_no_kido_output_is_refused(scenes, tmp_path: Path, monkeypatch, capsys) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("someone else's file\n")
    code, _, stderr = kido(monkeypatch, capsys, "optimize", scenes["good"], "--out", out, *FAST,
                           scenes["requirements"])
    assert code == 2 and "not empty and not a kido output folder" in stderr and "Traceback" not in stderr
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    assert (out / "notes.txt").read_text() == "someone else's file\n"


def test_a_scene_without_a_task_needs_one(scenes, tmp_path: Path, monkeypatch, capsys) -> None:
    out = tmp_path / "out"
    code, _, stderr = kido(monkeypatch, capsys, "optimize", scenes["no_task"], "--out", out, *FAST,
                           scenes["requirements"])
    assert_rejected(code, stderr, "no task reference", out)


def test_a_nan_objective_stops_with_nothing_written(scenes, tmp_path: Path, monkeypatch, capsys) -> None:
    from kido_warp.optimize.warp_grad import IlluminanceModel

    forward = IlluminanceModel.forward
    calls = []

    def poisoned(self, position, rotation, dimming):
        calls.append(1)
        E = forward(self, position, rotation, dimming)
        return np.where(np.arange(E.size) == 3, np.nan, E) if len(calls) > 1 else E  # NaN once it moves

    monkeypatch.setattr(IlluminanceModel, "forward", poisoned)
    out = tmp_path / "out"
    code, _, stderr = kido(monkeypatch, capsys, "optimize", scenes["good"], "--out", out, "--starts", 1, *FAST,
                           scenes["requirements"])
    lines = [line for line in stderr.splitlines() if "objective is not finite" in line]
    assert code == 2 and len(lines) == 1 and "after step 1" in lines[0] and "Traceback" not in stderr
    assert not out.exists()


@pytest.fixture
def catalogue(tmp_path: Path) -> Path:
    """Two products of the smooth distribution: "small" (½, 10 W) and "big" (×2, 45 W); and an unrated one apart."""
    from test_catalogue import write_product

    folder = tmp_path / "catalogue"
    folder.mkdir()
    write_product(folder, "small", 0.5, 10.0)
    write_product(folder, "big", 2.0, 45.0)
    unrated = tmp_path / "unrated"
    unrated.mkdir()
    write_product(unrated, "unrated", 1.0, None)
    return folder


def test_the_catalogue_search_end_to_end(scenes, catalogue: Path, tmp_path: Path, monkeypatch, capsys) -> None:
    out = tmp_path / "out"
    code, stdout, stderr = kido(monkeypatch, capsys, "optimize", scenes["good"], "--out", out, "--catalogue",
                                catalogue, "--objective", "power", "--max-steps", 40, *FAST, scenes["requirements"],
                                "--samples", 4, "--verify-samples", 64)
    assert code == 0, stderr
    report = json.loads((out / "report.json").read_text())
    chosen, count = report["catalogue"]["chosen"], report["catalogue"]["count"]
    assert "big: best regular grid" in stderr and "small: best regular grid" in stderr  # a line per product's grids
    assert f"{chosen} × {count}: complies" in stderr  # and per layout tried
    assert report["catalogue"]["start"].startswith("regular grid") and report["catalogue"]["objective"] == "power"
    assert "chosen: " in stdout and report["after"]["verdict"] == "pass"
    products = {p["name"]: p for p in report["catalogue"]["products"]}
    assert sorted(products) == ["big", "small"] and report["settings"]["objective"] == "power"
    tried = [t for p in products.values() for t in p["tried"]]
    assert all(t["compliant"] or t["reason"] for t in tried)
    assert report["power_W"] == pytest.approx(min(t["power_W"] for t in tried if t["compliant"]))
    after = report["layout"]["after"]
    assert len(after) == report["catalogue"]["count"] and {e["file"] for e in after} == {f"{chosen}.ies"}
    watts = products[chosen]["watts"]
    assert report["installed_W"] == pytest.approx(watts * len(after))
    assert report["power_W"] == pytest.approx(watts * sum(e["dimming"] for e in after))
    assert report["installed_W_before"] is None  # the scene's lamp states no wattage
    active = [c for c in report["constraints"] if c["active"]]
    assert any(c["quantity"].startswith("E_") for c in active)  # power pushes the binding average onto its target
    assert all(c["margin"] >= 0 for c in report["constraints"] if c["verdict"] == "pass" and c["limit"])
    assert (out / f"{chosen}.ies").is_file()
    code, _, stderr = kido(monkeypatch, capsys, "simulate", out / "optimized.gltf", "--out", tmp_path / "sim",
                           "--device", "cpu", "--bounces", 2, "--samples", 64, "--requirements",
                           scenes["requirements"])
    assert code == 0, stderr
    assert json.loads((tmp_path / "sim" / "results.json").read_text())["verdict"] == report["after"]["verdict"]


CATALOGUE_BAD_INPUTS = {
    "empty": (lambda c: ["--catalogue", c.parent / "empty"], "no photometric file"),
    "unrated": (lambda c: ["--catalogue", c.parent / "unrated", "--objective", "power"], "unrated states none"),
    "cannot_comply": (lambda c: ["--catalogue", c / "small.ies", "--count", "1"], "no product complies"),
    "count_without_catalogue": (lambda c: ["--count", "3"], "--count needs --catalogue"),
    "bad_count": (lambda c: ["--catalogue", c, "--count", "4-2"], "--count takes N or MIN-MAX"),
    "objective": (lambda c: ["--objective", "cheapest"], "--objective takes one of compliance, power, cost"),
    "cost_without_catalogue": (lambda c: ["--objective", "cost"], "--objective cost needs --catalogue"),
    "unpriced": (lambda c: ["--catalogue", c, "--objective", "cost"], "needs every product's price: big, small"),
    "scene_unrated": (lambda c: ["--objective", "power"], "needs every luminaire's wattage"),
    "fix": (lambda c: ["--catalogue", c, "--fix", "lamp"], "--fix cannot be combined with --catalogue"),
}


@pytest.mark.parametrize("case", CATALOGUE_BAD_INPUTS)
def test_bad_catalogue_input(case: str, scenes, catalogue: Path, tmp_path: Path, monkeypatch, capsys) -> None:
    (catalogue.parent / "empty").mkdir(exist_ok=True)
    options, message = CATALOGUE_BAD_INPUTS[case]
    out = tmp_path / "out"
    code, _, stderr = kido(monkeypatch, capsys, "optimize", scenes["good"], "--out", out, *options(catalogue), *FAST,
                           scenes["requirements"])
    if case == "cannot_comply":  # the search runs, then names the failing check of the largest count
        stderr = "\n".join(line for line in stderr.splitlines() if not line.startswith(("start ", "  step", "small")))
        assert re.search(r"small × 1: kido_rect_\w+: Ē ≥ 120 lx missed by \d+%", stderr), stderr
    assert_rejected(code, stderr, message, out)
