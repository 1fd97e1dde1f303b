"""kido_warp.output_set: whole output folders swapped in, files put into shared folders, all or nothing."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from kido_warp import output_set
from kido_warp.errors import KidoError
from kido_warp.output_set import MARKER, MARKER_TEXT, check_output_folder, replace_folder, write_files

OLD = {"results.json": b"old results", "surfaces/a.csv": b"old a", "surfaces/gone.csv": b"only in the old set"}
NEW = {"surfaces/a.csv": b"new a", "surfaces/b.csv": b"new b", "results.json": b"new results"}


def contents(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` by its relative path."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def old_set(tmp_path: Path) -> Path:
    out = tmp_path / "out"
    replace_folder(out, OLD)
    assert contents(out) == {**OLD, MARKER: MARKER_TEXT}
    return out


@pytest.fixture
def dead_pid() -> int:
    """The id of a process that has finished (and been reaped)."""
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_new_folder_and_its_parents_are_made(tmp_path: Path) -> None:
    out = tmp_path / "a" / "b" / "out"
    written = replace_folder(out, NEW)
    assert written == [out / name for name in NEW]
    assert contents(out) == {**NEW, MARKER: MARKER_TEXT}
    assert os.listdir(out.parent) == ["out"]  # no staging or old folder beside it


def test_a_kido_folder_is_replaced_as_a_whole(tmp_path: Path) -> None:
    out = old_set(tmp_path)
    replace_folder(out, NEW)
    assert contents(out) == {**NEW, MARKER: MARKER_TEXT}  # surfaces/gone.csv of the old set does not survive
    assert os.listdir(tmp_path) == ["out"]


def test_an_empty_folder_is_taken(tmp_path: Path) -> None:
    (tmp_path / "out").mkdir()
    replace_folder(tmp_path / "out", NEW)
    assert contents(tmp_path / "out") == {**NEW, MARKER: MARKER_TEXT}


def test_a_foreign_folder_is_refused_and_untouched(tmp_path: Path) -> None:
    home = tmp_path / "home"
    (home / "photos").mkdir(parents=True)
    (home / "results.json").write_bytes(b"mine")  # a known file name is no proof of ownership: the marker is
    before = contents(home)
    with pytest.raises(KidoError, match=r"home: not empty and not a kido output folder \(no \.kido-output\)") as e:
        replace_folder(home, NEW)
    assert "\n" not in str(e.value)
    assert contents(home) == before and sorted(os.listdir(tmp_path)) == ["home"]


def test_a_file_is_no_folder(tmp_path: Path) -> None:
    (tmp_path / "out").write_bytes(b"x")
    with pytest.raises(KidoError, match="exists and is not a folder"):
        check_output_folder(tmp_path / "out")
    with pytest.raises(KidoError, match="cannot create the output folder: .* is not a folder"):
        check_output_folder(tmp_path / "out" / "sub")
    assert (tmp_path / "out").read_bytes() == b"x"


def test_unwritable_parent() -> None:
    """/proc takes no new folders, not even from root (permission bits do not bind root)."""
    with pytest.raises(KidoError, match="^/proc/kido-out: cannot write the output: /proc is not writable$"):
        replace_folder("/proc/kido-out", NEW)


@pytest.mark.parametrize("failure", [OSError(28, "No space left on device"), KeyboardInterrupt()])
def test_failure_mid_write_leaves_the_old_set(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                              failure: BaseException) -> None:
    out = old_set(tmp_path)
    calls: list[int] = []
    real_fsync = os.fsync

    def failing_fsync(fd: int) -> None:
        calls.append(fd)
        if len(calls) == 2:
            raise failure
        real_fsync(fd)

    monkeypatch.setattr(output_set.os, "fsync", failing_fsync)
    expected = KidoError if isinstance(failure, OSError) else KeyboardInterrupt
    with pytest.raises(expected, match="No space left on device" if expected is KidoError else None):
        replace_folder(out, NEW)
    assert contents(out) == {**OLD, MARKER: MARKER_TEXT} and os.listdir(tmp_path) == ["out"]
    calls.clear()
    with pytest.raises(expected):
        replace_folder(tmp_path / "new" / "deeper" / "out", NEW)
    assert os.listdir(tmp_path) == ["out"]  # not even the parent folders it made


def test_failed_second_rename_restores_the_old_set(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = old_set(tmp_path)
    real_rename = os.rename

    def failing_rename(src: Path, dst: Path) -> None:
        if ".kido-tmp-" in Path(src).name:  # staging -> DIR; the rename back of the old set goes through
            raise OSError(5, "Input/output error")
        real_rename(src, dst)

    monkeypatch.setattr(output_set.os, "rename", failing_rename)
    with pytest.raises(KidoError, match=r"out: cannot write the output \(Input/output error\)"):
        replace_folder(out, NEW)
    assert contents(out) == {**OLD, MARKER: MARKER_TEXT} and os.listdir(tmp_path) == ["out"]


def test_sigint_during_the_swap_waits_for_it(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C between the two renames is delivered once the new set is in place."""
    out = old_set(tmp_path)
    real_rename, renames = os.rename, []
    sigint, sigterm = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)  # whatever they were

    def interrupted_rename(src: Path, dst: Path) -> None:
        real_rename(src, dst)
        renames.append(dst)
        if len(renames) == 1:
            signal.raise_signal(signal.SIGINT)

    monkeypatch.setattr(output_set.os, "rename", interrupted_rename)
    with pytest.raises(KeyboardInterrupt):
        replace_folder(out, NEW)
    assert len(renames) == 2 and renames[1] == out
    assert contents(out) == {**NEW, MARKER: MARKER_TEXT} and os.listdir(tmp_path) == ["out"]
    assert signal.getsignal(signal.SIGINT) is sigint  # the handlers are given back
    assert signal.getsignal(signal.SIGTERM) == sigterm


def test_leftovers_of_a_killed_run_are_repaired(tmp_path: Path, dead_pid: int) -> None:
    out = old_set(tmp_path)
    staging = tmp_path / f".out.kido-tmp-{dead_pid}-0123abcd"
    (staging / "surfaces").mkdir(parents=True)
    (staging / "surfaces" / "a.csv").write_bytes(b"half written")
    (tmp_path / f".out.kido-old-{dead_pid}-89abcdef").mkdir()  # an old set beside a new DIR: the swap was done
    check_output_folder(out)
    assert os.listdir(tmp_path) == ["out"] and contents(out) == {**OLD, MARKER: MARKER_TEXT}


def test_an_old_set_without_its_folder_is_restored(tmp_path: Path, dead_pid: int) -> None:
    """Killed between the swap's renames: DIR is missing, the old set beside it is the state to return to."""
    out = old_set(tmp_path)
    out.rename(tmp_path / f".out.kido-old-{dead_pid}-0123abcd")
    replace_folder(out, NEW)  # restored first, and as a kido folder then replaced
    assert contents(out) == {**NEW, MARKER: MARKER_TEXT} and os.listdir(tmp_path) == ["out"]
    out.rename(tmp_path / f".out.kido-old-{dead_pid}-0123abcd")
    check_output_folder(out)
    assert contents(out) == {**NEW, MARKER: MARKER_TEXT} and os.listdir(tmp_path) == ["out"]


def test_leftovers_of_a_running_process_are_left_alone(tmp_path: Path) -> None:
    old_set(tmp_path)
    with subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"]) as running:
        try:
            staging = tmp_path / f".out.kido-tmp-{running.pid}-0123abcd"
            staging.mkdir()
            check_output_folder(tmp_path / "out")
            assert staging.is_dir()
        finally:
            running.kill()


def test_clear_leftovers_waits_for_a_killed_writer_and_counts_an_unreaped_one_as_ended(tmp_path: Path) -> None:
    """After Ctrl-C, ``kido batch`` clears what its cancelled tasks were writing: their processes may take a
    moment to go, and one whose parent is gone may stay a zombie (a container's init need not reap)."""
    import threading

    old_set(tmp_path)
    with subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"]) as writer:
        staging = tmp_path / f".out.kido-tmp-{writer.pid}-0123abcd"
        staging.mkdir()
        output_set.clear_leftovers(tmp_path / "out")  # no wait: the writer runs, its folder stays
        assert staging.is_dir()
        threading.Timer(0.3, writer.kill).start()  # killed, never reaped while the wait lasts: a zombie
        output_set.clear_leftovers(tmp_path / "out", wait_s=10)
        assert not staging.exists() and writer.poll() is not None
    assert sorted(os.listdir(tmp_path)) == ["out"]


def test_a_symlinked_output_folder_stays_a_link(tmp_path: Path) -> None:
    real = old_set(tmp_path)
    (tmp_path / "link").symlink_to(real)
    replace_folder(tmp_path / "link", NEW)
    assert (tmp_path / "link").is_symlink() and contents(real) == {**NEW, MARKER: MARKER_TEXT}


def test_write_files_into_a_shared_folder(tmp_path: Path) -> None:
    (tmp_path / "mine.txt").write_bytes(b"mine")
    (tmp_path / "scene.gltf").write_bytes(b"old scene")
    written = write_files(tmp_path, {"lamp.ies": b"lamp", "scene.gltf": b"new scene"})
    assert written == [tmp_path / "lamp.ies", tmp_path / "scene.gltf"]
    assert contents(tmp_path) == {"lamp.ies": b"lamp", "mine.txt": b"mine", "scene.gltf": b"new scene"}


def test_write_files_never_overwrites_but_the_last(tmp_path: Path) -> None:
    (tmp_path / "lamp.ies").write_bytes(b"someone's lamp")
    with pytest.raises(KidoError, match="lamp.ies: appeared while writing; nothing written"):
        write_files(tmp_path, {"new.ies": b"new", "lamp.ies": b"lamp", "scene.gltf": b"scene"})
    assert contents(tmp_path) == {"lamp.ies": b"someone's lamp"}
    with pytest.raises(ValueError, match="plain file names"):
        write_files(tmp_path, {"sub/scene.gltf": b"scene"})
    with pytest.raises(KidoError, match=r"missing/plot.png: cannot write \(No such file or directory\)"):
        write_files(tmp_path / "missing", {"plot.png": b"png"})
    assert contents(tmp_path) == {"lamp.ies": b"someone's lamp"}


def test_the_helper_loads_without_warp_or_matplotlib() -> None:
    code = "import sys, kido_warp.output_set; print(sorted(m for m in ('warp', 'matplotlib') if m in sys.modules))"
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout == "[]\n"
