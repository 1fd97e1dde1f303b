"""Result files: results.json against the schema, CSV rows, all-or-nothing writing."""

from __future__ import annotations

import dataclasses
import io
import json
import os
import sys
import threading
import types
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from numpy.testing import assert_allclose
from PIL import Image

from kido_warp.evaluation import evaluate, outputs, plots
from kido_warp.evaluation.outputs import (
    CSV_HEADER,
    file_stems,
    output_files,
    results_document,
    surface_csv,
    write_results,
)
from kido_warp.result import SimulationResult
from kido_warp.scene.builder import SceneBuilder

SCHEMA = json.loads((Path(__file__).parent / "results.schema.json").read_text())
CSV_COORDINATE_ATOL = 5e-7
"""CSV coordinates are written with 6 decimals [m]."""
CSV_LUX_RTOL = 5e-7
"""Illuminance is written with 7 significant digits."""
NU, NV = 5, 3


def build_scene():
    return (SceneBuilder(task="34.2")
            .add_rect_grid("kido_rect_workspace_desk", (1, 0.8, 2), (3, 0.8, 2), (1, 0.8, 1), (NU, NV))
            .add_rect_grid("kido_rect_wall_x0", (0.01, 0, 3), (0.01, 0, 0), (0.01, 3, 3), (2, 2))
            .add_cyl_grid("kido_cyl_activity_person", (2, 1.2, 1), 0.4, 0.3, (6, 2))
            .build())


@pytest.fixture(scope="module")
def evaluated():
    scene = build_scene()
    points = scene.points()
    E = 400 + 100 * points[:, 0] + 10 * points[:, 2]  # varies along x and z, so the orientation shows
    result = SimulationResult(E, 0.01 * E, 0.8 * E, scene.surface_offsets(), samples=32, bounces=3, seed=7,
                              device="cpu", time_s=1.5, compile_s=0.5,
                              effects={"direct": True, "occlusion": False, "indirect": True, "spectral": False})
    return scene, result, evaluate(scene, result)


def test_results_json_follows_the_schema(evaluated) -> None:
    scene, result, evaluation = evaluated
    document = results_document(evaluation, result, scene="room.gltf", load_s=0.25)
    text = json.dumps(document, allow_nan=False)
    jsonschema.validate(json.loads(text), SCHEMA)
    assert {k: document[k] for k in ("scene", "device", "samples", "bounces", "seed", "time_s", "load_s",
                                     "compile_s")} == {"scene": "room.gltf", "device": "cpu", "samples": 32,
                                                       "bounces": 3, "seed": 7, "time_s": 1.5, "load_s": 0.25,
                                                       "compile_s": 0.5}
    assert document["effects"] == result.effects
    desk = document["surfaces"][0]
    m = evaluation.surfaces[0].metrics
    expected = {"name": "kido_rect_workspace_desk", "shape": "rect", "type": "workspace", "resolution": [NU, NV],
                "E_avg": m.E_avg, "E_min": m.E_min, "E_max": m.E_max, "U_o": m.U_o, "stderr_avg": m.stderr_avg,
                "task": "34.2", "csv": "surfaces/kido_rect_workspace_desk.csv"}
    assert {key: desk[key] for key in expected} == expected
    for entry, s in zip(document["surfaces"], evaluation.surfaces, strict=True):
        assert (entry["verdict"], entry["compliant"]) == (s.verdict, s.compliant)
        assert entry["compliant"] == {"pass": True, "fail": False}.get(entry["verdict"])
    assert [c["quantity"] for c in desk["checks"]] == ["E_m_r", "U_o", "E_m_m"]
    assert (document["verdict"], document["compliant"]) == (evaluation.verdict, evaluation.compliant)


def test_glare_energy_and_warnings_follow_the_schema(evaluated) -> None:
    from kido_warp.evaluation.energy import Energy
    from kido_warp.evaluation.glare import rate
    from kido_warp.scene.model import Observer

    scene, result, evaluation = evaluated
    eye = Observer("kido_obs_1", (1.0, 1.2, 0.0), (0.0, 0.0, 1.0), (0.0, 1.0, 0.0))
    glare = [rate(eye, [], [], 100.0, 1.0, 19.0)]
    energy = Energy(100.0, 50.0, 10.0, 80.0, 10.0)
    document = results_document(evaluation, result, scene="room.gltf", load_s=0.0, glare=glare, energy=energy,
                                warnings=["lamp: lies outside the geometry"])
    jsonschema.validate(json.loads(json.dumps(document, allow_nan=False)), SCHEMA)
    assert document["glare"][0]["name"] == "kido_obs_1" and document["glare"][0]["verdict"] == "pass"
    assert document["energy"]["installed_W"] == 100.0 and document["warnings"] == ["lamp: lies outside the geometry"]
    bare = results_document(evaluation, result, scene="room.gltf", load_s=0.0)
    assert bare["glare"] == [] and bare["energy"] is None and bare["warnings"] == []


def test_csv_rows_are_i_major_with_world_coordinates(evaluated) -> None:
    scene, result, evaluation = evaluated
    desk = evaluation.surfaces[0]
    text = surface_csv(desk)
    assert text.splitlines()[0] == CSV_HEADER
    rows = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1)
    assert rows.shape == (NU * NV, 10)
    i, j = np.divmod(np.arange(NU * NV), NV)
    assert_allclose(rows[:, 0], i)
    assert_allclose(rows[:, 1], j)
    assert_allclose(rows[:, 2:5], scene.surfaces[0].points, atol=CSV_COORDINATE_ATOL)
    assert_allclose(rows[:, 5:8], scene.surfaces[0].normals, atol=CSV_COORDINATE_ATOL)
    assert_allclose(rows[:, 8], desk.E_lux, rtol=CSV_LUX_RTOL)
    assert_allclose(rows[:, 9], desk.stderr_lux, rtol=CSV_LUX_RTOL)
    # Row (i, j) = p00 + (p10 − p00)(i + ½)/nu + (p01 − p00)(j + ½)/nv (docs/conventions.md), checked on one row.
    p00, p10, p01 = np.array([1, 0.8, 2]), np.array([3, 0.8, 2]), np.array([1, 0.8, 1])
    assert_allclose(rows[1 * NV + 2, 2:5], p00 + (p10 - p00) * 1.5 / NU + (p01 - p00) * 2.5 / NV, atol=1e-6)


def test_a_partial_surface_writes_only_its_cells() -> None:
    full = build_scene().surfaces[0]
    cells = np.array([0, 1, 2, 3, 5, 6, 8, 14])  # a band around the grid: (i, j) from grid_ij, not row numbers
    partial = dataclasses.replace(full, points=full.points[cells], normals=full.normals[cells], cells=cells)
    scene = dataclasses.replace(build_scene(), surfaces=[partial])
    E = np.linspace(100, 800, len(cells))
    s = evaluate(scene, SimulationResult(E, 0.01 * E, E, scene.surface_offsets())).surfaces[0]
    rows = np.loadtxt(io.StringIO(surface_csv(s)), delimiter=",", skiprows=1)
    assert rows.shape == (len(cells), 10)
    assert_allclose(rows[:, :2], np.column_stack(np.divmod(cells, NV)))
    assert_allclose(rows[:, 2:5], full.points[cells], atol=CSV_COORDINATE_ATOL)
    assert_allclose(rows[:, 8], E, rtol=CSV_LUX_RTOL)


def test_csv_keeps_its_digits_for_extreme_values() -> None:
    scene = build_scene()
    E = np.full(scene.point_count, 1234567.0)
    E[0], E[1] = 0.0, 3.25e-5
    s = evaluate(scene, SimulationResult(E, 0 * E, E, scene.surface_offsets())).surfaces[0]
    rows = np.loadtxt(io.StringIO(surface_csv(s)), delimiter=",", skiprows=1)
    assert_allclose(rows[:, 8], E[:NU * NV], rtol=CSV_LUX_RTOL, atol=0)


def test_csv_text_is_each_row_formatted_alone() -> None:
    """The constant columns formatted once into the row give the very text of formatting every row alone,
    also for a column of 0.0 and -0.0 (equal, but printed apart) and for an empty surface."""
    scene = build_scene()
    full = scene.surfaces[0]
    normals = full.normals.copy()
    normals[:, 0] = 0.0
    normals[::2, 0] = -0.0
    surface = dataclasses.replace(full, normals=normals)
    E = np.linspace(0.0, 900.0, full.point_count)
    s = evaluate(dataclasses.replace(scene, surfaces=[surface]),
                 SimulationResult(E, 0 * E + 1.5, E, (0, full.point_count))).surfaces[0]
    i, j = s.surface.grid_ij
    expected = [CSV_HEADER] + [
        f"{i[k]},{j[k]},{p[0]:.6f},{p[1]:.6f},{p[2]:.6f},{n[0]:.6f},{n[1]:.6f},{n[2]:.6f},{e:.7g},{u:.7g}"
        for k, (p, n, e, u) in enumerate(zip(surface.points, normals, s.E_lux, s.stderr_lux, strict=True))]
    text = surface_csv(s)
    assert "-0.000000" in text and text == "\n".join(expected) + "\n"
    empty = dataclasses.replace(s, surface=dataclasses.replace(full, points=full.points[:0], normals=normals[:0],
                                                               cells=np.zeros(0, np.int64)),
                                E_lux=s.E_lux[:0], stderr_lux=s.stderr_lux[:0])
    assert surface_csv(empty) == CSV_HEADER + "\n"


def test_write_results_writes_the_whole_set(tmp_path: Path, evaluated) -> None:
    _, result, evaluation = evaluated
    out = tmp_path / "new" / "out"
    written = write_results(out, evaluation, result, scene="room.gltf", load_s=0.1)
    names = sorted(str(p.relative_to(out)) for p in written)
    stems = file_stems(evaluation)
    assert names == sorted(["results.json", "overview.png"] + [f"surfaces/{s}.{e}" for s in stems
                                                               for e in ("csv", "png")])
    assert written[-1].name == "results.json"  # renamed last: its presence marks a complete set
    jsonschema.validate(json.loads((out / "results.json").read_text()), SCHEMA)
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]


def test_pngs_drawn_in_worker_processes_equal_those_drawn_here(evaluated, monkeypatch) -> None:
    scene, result, evaluation = evaluated
    document = results_document(evaluation, result, scene="room.gltf", load_s=0.0)
    monkeypatch.setattr(outputs, "png_workers", lambda count: 2)
    forked = output_files(evaluation, document, model=scene)
    monkeypatch.setattr(outputs, "png_workers", lambda count: 0)
    assert output_files(evaluation, document, model=scene) == forked
    assert list(forked)[-1] == "results.json"


@pytest.mark.parametrize("workers", [2, 0])
def test_the_report_gets_the_very_plans_of_the_pngs(evaluated, monkeypatch, workers: int) -> None:
    scene, result, evaluation = evaluated
    document = results_document(evaluation, result, scene="room.gltf", load_s=0.0)
    monkeypatch.setattr(outputs, "png_workers", lambda count: workers)
    given = []

    def report(plans) -> bytes:
        given.extend(plans)
        return b"%PDF"

    files = output_files(evaluation, document, model=scene, report=report)
    assert list(files)[-2:] == [outputs.REPORT_FILE, "results.json"] and files[outputs.REPORT_FILE] == b"%PDF"
    assert len(given) == len(evaluation.surfaces)
    for plan, s, entry in zip(given, evaluation.surfaces, document["surfaces"], strict=True):
        assert plan.png == files[entry["png"]]  # drawn once: the report's plan is the PNG's
        with Image.open(io.BytesIO(plan.png)) as png:
            page = np.asarray(png.convert("RGB"))
        assert png.info["dpi"] == pytest.approx((plots.DPI, plots.DPI), abs=0.1)
        top = round(plots.picture_top_in(s) * plan.dpi)
        np.testing.assert_array_equal(plan.picture.rgb(), page[top:])  # the page below its title block
        assert plan.picture_in == pytest.approx((page.shape[1] / plots.DPI, (page.shape[0] - top) / plots.DPI))


def test_no_fork_while_a_foreign_thread_runs_or_jax_is_loaded(monkeypatch) -> None:
    if sys.platform != "linux" or len(os.sched_getaffinity(0)) < 2:
        pytest.skip("PNG workers are forked on Linux with 2 or more cores only")
    main = threading.main_thread()
    pool = threading.Thread(target=lambda: None, name=f"{outputs.IDLE_POOL_THREADS[0]}_0")
    # The threads this process has are whatever earlier tests left running: the rule is tested on stated ones.
    monkeypatch.setattr(threading, "enumerate", lambda: [main, pool])
    monkeypatch.delitem(sys.modules, "jax", raising=False)  # earlier tests may have imported it
    assert outputs.png_workers(14) >= 2  # kido's own idle CPU pool does not hold a fork back
    assert outputs.png_workers(2) == 0  # too few to pay for the processes
    monkeypatch.setitem(sys.modules, "jax", types.ModuleType("jax"))
    assert outputs.png_workers(14) == 0  # JAX's native threads are invisible to threading.enumerate
    monkeypatch.delitem(sys.modules, "jax")
    other = threading.Thread(target=lambda: None, name="someone-else")
    monkeypatch.setattr(threading, "enumerate", lambda: [main, pool, other])
    assert outputs.png_workers(14) == 0


def test_file_stems_are_safe_and_unique() -> None:
    scene = (SceneBuilder()
             .add_rect_grid("kido_rect_wall_a/b", (0, 0, 1), (0, 0, 0), (0, 1, 1), (1, 1))
             .add_rect_grid("kido_rect_wall_a_b", (0, 0, 2), (0, 0, 1), (0, 1, 2), (1, 1))
             .add_rect_grid("kido_rect_wall_A:B", (0, 0, 3), (0, 0, 2), (0, 1, 3), (1, 1))
             .build())
    result = SimulationResult(np.ones(3), np.zeros(3), np.ones(3), scene.surface_offsets())
    assert file_stems(evaluate(scene, result)) == ["kido_rect_wall_a_b", "kido_rect_wall_a_b_2",
                                                   "kido_rect_wall_A_B_3"]
