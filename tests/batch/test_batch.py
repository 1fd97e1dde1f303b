"""``kido batch`` on a local 2-worker Ray cluster: the same files as ``kido simulate``, failures, retries, resume."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pyarrow.parquet as pq
import pytest
import ray
from conftest import run_kido

from kido_warp.batch import Cluster, run_batch
from kido_warp.batch.runner import BATCH_MARKER, TASK_NAME
from kido_warp.batch.summary import COLUMNS
from kido_warp.jobs import SimulateOptions
from kido_warp.scene.builder import SceneBuilder
from kido_warp.scene.export import save_gltf

WORKERS = 2

OPTIONS = SimulateOptions(samples=8, bounces=2, device="cpu")
TIMINGS = ("time_s", "load_s", "compile_s")
"""results.json fields that are wall times (differ between any two runs)."""


def room(width: float = 3.0, *, resolution: tuple[int, int] = (6, 4)) -> SceneBuilder:
    """A small closed room with one point light and a desk grid (task 34.2); ``width`` along x [m]."""
    return (SceneBuilder(task="34.2")
            .add_room((width, 2.5, 2.0), floor=0.2, walls=0.5, ceiling=0.7)
            .add_point_light("lamp", (width / 2, 2.3, 1.0), 800.0)
            .add_rect_grid("kido_rect_workspace_desk", (0.5, 0.75, 1.5), (width - 0.5, 0.75, 1.5),
                           (0.5, 0.75, 0.5), resolution))


@pytest.fixture(scope="session")
def cluster() -> Iterator[None]:
    """A local Ray cluster with 2 worker CPUs, shared by the session's batch tests (workers stay warm)."""
    ray.init(num_cpus=WORKERS, include_dashboard=False, log_to_driver=False, logging_level="error")
    yield
    ray.shutdown()


@pytest.fixture(scope="session")
def rooms(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder of three small rooms of different widths."""
    folder = tmp_path_factory.mktemp("rooms")
    for name, width in (("narrow", 3.0), ("medium", 4.0), ("wide", 5.0)):
        save_gltf(room(width).build(), folder / f"{name}.gltf")
    return folder


def files_of(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` by its relative path."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def without_timings(data: bytes) -> dict:
    document = json.loads(data)
    for key in TIMINGS:
        assert key in document
        document.pop(key)
    return document


def read_summary(out: Path, *, observers: bool = False) -> list[dict[str, str]]:
    """The rows of summary.csv: the surfaces' and unfinished scenes' (with ``observers``: the UGR rows only)."""
    with open(out / "summary.csv", newline="") as stream:
        return [r for r in csv.DictReader(stream) if (r["type"] == "observer") == observers]


def test_results_equal_single_simulate_runs(cluster, rooms: Path, tmp_path: Path, monkeypatch, capsys) -> None:
    manifest = tmp_path / "batch.toml"
    manifest.write_text(f'[defaults]\nsamples = 8\nbounces = 2\ndevice = "cpu"\n\n'
                        f'[[scene]]\npath = "{rooms / "narrow.gltf"}"\nseed = 7\nname = "narrow_seed7"\n\n'
                        f'[[scene]]\npath = "{rooms}"\n')
    out = tmp_path / "runs"
    outcomes = run_batch([manifest], out, cluster=Cluster(retries=0))
    assert [(o.name, o.status) for o in outcomes] == [("narrow_seed7", "done"), ("medium", "done"),
                                                      ("narrow", "done"), ("wide", "done")]
    for name, scene, seed in (("narrow_seed7", "narrow", 7), ("medium", "medium", 0), ("wide", "wide", 0)):
        single = tmp_path / f"single_{name}"
        status, _, err = run_kido(monkeypatch, capsys, "simulate", rooms / f"{scene}.gltf", "--samples", 8,
                                  "--bounces", 2, "--device", "cpu", "--seed", seed, "--out", single)
        assert status == 0, err
        batch_files, single_files = files_of(out / name), files_of(single)
        assert batch_files.keys() == single_files.keys()
        for path, data in single_files.items():  # CSVs, PNGs, marker: bitwise; results.json: all but the timings
            if path == "results.json":
                assert without_timings(batch_files[path]) == without_timings(data)
            else:
                assert batch_files[path] == data, path
    narrow = json.loads((out / "narrow" / "results.json").read_text())
    seeded = json.loads((out / "narrow_seed7" / "results.json").read_text())
    assert narrow["surfaces"][0]["E_avg"] != seeded["surfaces"][0]["E_avg"]  # the seed reached the task

    rows = read_summary(out)
    # One row per surface: the desk's, then the bands kido derives around it where the room leaves space for them.
    assert [r["scene"] for r in rows if r["type"] == "workspace"] == ["narrow_seed7", "medium", "narrow", "wide"]
    assert {r["type"] for r in rows} <= {"workspace", "surrounding", "background"}
    ugr = read_summary(out, observers=True)  # the UGR rows: one per observer, as results.json has them
    glare = narrow["glare"]
    assert [(r["surface"], r["verdict"] or None) for r in ugr if r["scene"] == "narrow"] == [
        (g["name"], g["verdict"]) for g in glare]
    desk = next(r for r in rows if r["scene"] == "narrow" and r["type"] == "workspace")
    assert float(desk["E_avg"]) == narrow["surfaces"][0]["E_avg"]  # full precision
    assert desk["verdict"] == narrow["surfaces"][0]["verdict"] and desk["error"] == ""
    table = [r for r in pq.read_table(out / "summary.parquet").to_pylist() if r["type"] != "observer"]
    assert list(table[0]) == list(COLUMNS)
    assert [(r["scene"], r["E_avg"]) for r in table] == [(r["scene"], float(r["E_avg"])) for r in rows]


def test_bad_scene_is_reported_and_the_others_complete(cluster, rooms: Path, tmp_path: Path) -> None:
    folder = tmp_path / "scenes"
    shutil.copytree(rooms, folder)
    (folder / "broken.gltf").write_text('{"asset": {"version": "2.0"}, "nodes": [')
    out = tmp_path / "runs"
    outcomes = {o.name: o for o in run_batch([folder], out, OPTIONS, Cluster(retries=1))}
    assert {name: o.status for name, o in outcomes.items()} == {
        "broken": "failed", "medium": "done", "narrow": "done", "wide": "done"}
    assert "broken.gltf" in outcomes["broken"].reason and "\n" not in outcomes["broken"].reason
    assert not (out / "broken").exists()
    assert not [p.name for p in out.iterdir() if "kido-tmp" in p.name]
    failed = [r for r in read_summary(out) if r["scene"] == "broken"]
    assert failed == [{"scene": "broken", "surface": "", "type": "", "task": "", "E_avg": "", "U_o": "",
                       "verdict": "failed", "error": outcomes["broken"].reason, "UGR": ""}]


def test_rerun_skips_complete_scenes_and_redoes_missing_or_partial(cluster, rooms: Path, tmp_path: Path) -> None:
    out = tmp_path / "runs"
    assert {o.status for o in run_batch([rooms], out, OPTIONS)} == {"done"}
    before = {name: files_of(out / name) for name in ("medium", "narrow", "wide")}
    kept = (out / "narrow" / "results.json").stat().st_mtime_ns
    shutil.rmtree(out / "medium")  # missing
    (out / "wide" / "results.json").unlink()  # partial (as if the folder were edited by hand)

    outcomes = {o.name: o.status for o in run_batch([rooms], out, OPTIONS)}
    assert outcomes == {"medium": "done", "narrow": "skipped", "wide": "done"}
    assert (out / "narrow" / "results.json").stat().st_mtime_ns == kept
    for name in ("medium", "wide"):
        again = files_of(out / name)
        assert again.keys() == before[name].keys()
        assert without_timings(again["results.json"]) == without_timings(before[name]["results.json"])
        csv_file = "surfaces/kido_rect_workspace_desk.csv"
        assert again[csv_file] == before[name][csv_file]
    assert [r["scene"] for r in read_summary(out) if r["type"] == "workspace"] == ["medium", "narrow", "wide"]
    # ↑ the skipped scene too

    other = {o.name: o.status for o in run_batch([rooms], out, SimulateOptions(samples=8, bounces=2, seed=1,
                                                                                device="cpu"))}
    assert other == {"medium": "done", "narrow": "done", "wide": "done"}  # other settings: nothing is complete


def _descends_from_this_process(pid: int) -> bool:
    """Whether ``pid`` is a descendant of this process (a worker of the cluster this test started)."""
    while pid > 1:
        pid = int((Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[1])
        if pid == os.getpid():
            return True
    return False


def _kill_first_busy_worker(timeout_s: float = 60.0) -> int:
    """SIGKILL the first worker of this test's cluster whose title says it runs a scene task; its pid (workers of
    other Ray clusters on the machine, e.g. another test run's, are left alone)."""
    title = f"ray::{TASK_NAME}".encode()
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for entry in Path("/proc").iterdir():
            try:
                busy = (entry.name.isdigit() and (entry / "cmdline").read_bytes().startswith(title)
                        and _descends_from_this_process(int(entry.name)))
            except OSError:
                continue
            if busy:
                os.kill(int(entry.name), signal.SIGKILL)
                return int(entry.name)
        time.sleep(0.02)
    raise AssertionError("no worker ran a scene task")


@pytest.mark.parametrize(("retries", "status"), [(1, "done"), (0, "failed")])
def test_worker_killed_mid_task(cluster, tmp_path: Path, retries: int, status: str) -> None:
    folder = tmp_path / "scenes"
    folder.mkdir()
    save_gltf(room(3.0, resolution=(32, 32)).build(), folder / "slow.gltf")
    out = tmp_path / "runs"
    options = SimulateOptions(bounces=8, device="cpu", time_limit=2.0)  # a task of about 2 s on any machine
    outcomes = []
    cluster_ = Cluster(retries=retries)
    runner = threading.Thread(target=lambda: outcomes.extend(run_batch([folder], out, options, cluster_)))
    runner.start()
    pid = _kill_first_busy_worker()
    runner.join(timeout=120)
    assert pid > 0 and not runner.is_alive()
    assert [o.status for o in outcomes] == [status]
    if status == "done":
        assert json.loads((out / "slow" / "results.json").read_text())["samples"] > 0
    else:
        assert "worker died" in outcomes[0].reason
        assert not (out / "slow").exists()
        assert read_summary(out)[0]["verdict"] == "failed"


def test_ctrl_c_keeps_finished_scenes(cluster, rooms: Path, tmp_path: Path) -> None:
    out = tmp_path / "runs"
    finished = []

    def interrupt(outcome) -> None:
        finished.append(outcome.name)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_batch([rooms], out, OPTIONS, report=interrupt)
    rows = {r["scene"]: r["verdict"] for r in read_summary(out)}
    assert len(finished) == 1 and rows[finished[0]] not in ("interrupted", "failed")
    assert (out / finished[0] / "results.json").is_file() and (out / BATCH_MARKER).is_file()
    others = {name: v for name, v in rows.items() if name != finished[0]}
    assert len(others) == 2 and "interrupted" in others.values()  # the task started last cannot have finished
    for name, verdict in others.items():
        # A task running beside the reported one may finish its folder before the cancel reaches it (CI saw
        # it): then it counts as done; a cancelled task never leaves a partial folder.
        complete = (out / name / "results.json").is_file()
        assert verdict != "failed" and (verdict == "interrupted") != complete, (name, verdict)
        assert complete or not (out / name).exists()
    assert {o.status for o in run_batch([rooms], out, OPTIONS)} <= {"done", "skipped"}


def test_sweep_scenes_are_written_and_simulated(cluster, rooms: Path, tmp_path: Path, monkeypatch, capsys) -> None:
    lamp = Path(__file__).parents[2] / "scenes" / "luminaires" / "isotropic_1000cd.ies"
    manifest = tmp_path / "sweep.toml"
    manifest.write_text(f'[[sweep]]\nscene = "{rooms / "narrow.gltf"}"\nproducts = ["{lamp}"]\n'
                        f'layouts = ["2x1"]\nreflectances = [{{}}, {{"*floor" = 0.0}}]\n')
    out = tmp_path / "runs"
    outcomes = run_batch([manifest], out, OPTIONS)
    names = ["narrow-isotropic_1000cd-2x1-r0", "narrow-isotropic_1000cd-2x1-r1"]
    assert [(o.name, o.status) for o in outcomes] == [(name, "done") for name in names]
    dark_floor, grey_floor = (json.loads((out / n / "results.json").read_text())["surfaces"][0]["E_avg"]
                              for n in reversed(names))
    assert dark_floor < grey_floor  # the floor's reflected light is gone
    scene = out / ".sweep" / names[1] / f"{names[1]}.gltf"
    assert json.loads((out / names[1] / "results.json").read_text())["scene"] == str(scene)
    status, _, err = run_kido(monkeypatch, capsys, "simulate", scene, "--samples", 8, "--bounces", 2,
                              "--device", "cpu", "--out", tmp_path / "single")
    assert status == 0, err
    assert files_of(tmp_path / "single")["surfaces/kido_rect_workspace_desk.csv"] == files_of(out / names[1])[
        "surfaces/kido_rect_workspace_desk.csv"]


def _report_without_timings(data: bytes) -> dict:
    report = json.loads(data)
    for part, key in [(report, "load_s"), (report, "optimiser_time_s"),
                      *((part, "time_s") for part in (report, report["before"], report["after"], *report["starts"]))]:
        part.pop(key)
    return report


def test_optimize_equals_single_kido_optimize(cluster, rooms: Path, tmp_path: Path, monkeypatch, capsys) -> None:
    manifest = tmp_path / "optimize.toml"
    manifest.write_text(f'[[scene]]\npath = "{rooms / "wide.gltf"}"\nbounces = 2\ndevice = "cpu"\n'
                        'optimize = { samples = 2, verify_samples = 8, opt_resolution = "6", max_steps = 3, '
                        'starts = 1 }\n')
    out = tmp_path / "runs"
    assert [o.status for o in run_batch([manifest], out)] == ["done"]
    single = tmp_path / "single"
    status, _, err = run_kido(monkeypatch, capsys, "optimize", rooms / "wide.gltf", "--bounces", 2, "--device", "cpu",
                              "--samples", 2, "--verify-samples", 8, "--opt-resolution", 6, "--max-steps", 3,
                              "--starts", 1, "--out", single)
    assert status == 0, err
    batch_files, single_files = files_of(out / "wide"), files_of(single)
    assert batch_files.keys() == single_files.keys()
    for path, data in single_files.items():
        if path == "report.json":
            assert _report_without_timings(batch_files[path]) == _report_without_timings(data)
        else:
            assert batch_files[path] == data, path
    assert read_summary(out)[0]["verdict"] == json.loads(single_files["report.json"])["after"]["surfaces"][0][
        "verdict"]


def test_kido_batch_ctrl_c_exit_130_keeps_finished_scenes(rooms: Path, tmp_path: Path) -> None:
    """A real Ctrl-C (SIGINT to the whole process group, as a terminal sends it) to ``kido batch`` with its own
    local cluster: exit status 130, the finished scenes complete, the others listed as interrupted, nothing
    partial."""
    folder = tmp_path / "scenes"
    folder.mkdir()
    for k in range(6):
        save_gltf(room(3.0 + k, resolution=(16, 16)).build(), folder / f"r{k}.gltf")
    out = tmp_path / "runs"
    command = [sys.executable, "-c", "from kido_warp.cli import main; main()", "batch", str(folder), "--out",
               str(out), "--cpus", "2", "--bounces", "8", "--device", "cpu", "--time-limit", "2"]
    process = subprocess.Popen(command, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 90
    while not list(out.glob("*/results.json")) and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGINT)
    _, err = process.communicate(timeout=90)
    assert process.returncode == 130, err.decode()[-2000:]
    rows = read_summary(out)
    done = {r["scene"] for r in rows if r["verdict"] not in ("interrupted", "failed")}
    assert done and len({r["scene"] for r in rows}) == 6
    assert {r["verdict"] for r in rows if r["scene"] not in done} <= {"interrupted"}
    assert {p.name for p in out.iterdir()} == {*done, "summary.csv", "summary.parquet", BATCH_MARKER}
    for name in done:
        assert (out / name / "results.json").is_file()
