"""All-or-nothing output: a run's files appear together or not at all, also when it is interrupted.

Every set is first written in full into a staging folder beside its destination (same filesystem, so that the
final step is a rename), each file flushed to disk, then renamed in with SIGINT (Ctrl-C), SIGTERM and SIGHUP
held back until the renames are done. Two kinds of destination:

* :func:`replace_folder` — an **output folder** (``--out DIR``) that kido owns as a whole. The set is staged in
  ``DIR.parent/.DIR.kido-tmp-<pid>-<token>``, then ``DIR`` is renamed to ``.DIR.kido-old-<pid>-<token>``, the
  staging folder to ``DIR``, and the old folder is removed. ``DIR`` is at every instant either exactly as it was
  or wholly new (files of the previous set that the new one lacks do not survive), save for the instant between
  the two renames, when it is absent and the old set lies beside it. The folder above ``DIR`` must be writable.
* :func:`write_files` — files put **into a folder kido does not own** (a scene and its photometric files, a
  plot). All but the last file of the set must be new names; the last one (the file that names the others, e.g.
  the ``.gltf``) may replace an existing file, atomically, and is renamed last.

**Ownership.** An output folder holds a marker file :data:`MARKER` (written with every set). ``DIR`` is
replaced only if it does not exist, is empty, or holds the marker; any other folder (``--out ~``) is refused
with a one-line :class:`~kido_warp.errors.KidoError` and left untouched. A file name such as
``results.json`` is no proof that kido made a folder; the marker is (a folder of an older kido without it
must be emptied or removed by hand once).

**Interruptions.** An exception or KeyboardInterrupt before the renames removes the staging folder and leaves
the destination as it was; a failed rename is undone. A SIGINT, SIGTERM or SIGHUP during the renames takes
effect once they are done (the new set is then complete). What only an uncatchable kill (SIGKILL, power
loss) can leave, and how the next write to the same destination repairs it (leftovers of processes still
running are left alone):

* a staging folder: removed;
* an old output folder beside a new ``DIR``: removed (the second rename had happened);
* an old output folder and no ``DIR`` (killed between the two renames): renamed back to ``DIR``;
* with :func:`write_files`, killed between its renames: the new files other than the last beside the
  previous last file (never a mixed file; the last file is either old or new).

Signals are held back on the main thread, the only one whose Python code they interrupt; leftovers are
recognised by process ids on POSIX systems only (elsewhere they are left alone).
"""

from __future__ import annotations

import os
import re
import secrets
import shutil
import signal
import threading
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from os import PathLike
from pathlib import Path, PurePosixPath

from kido_warp.errors import KidoError

MARKER = ".kido-output"
"""Name of the marker file that makes a folder a kido output folder (replaced as a whole by the next run)."""
MARKER_TEXT = (b"This folder is a kido output set. The next kido run with --out here replaces the whole folder:\n"
               b"keep no other files in it.\n")
HELD_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))
"""Signals held back while a set is renamed in (SIGHUP: the terminal closed)."""
_STAGING, _OLD = "tmp", "old"


def check_output_folder(folder: str | PathLike[str]) -> None:
    """Make sure :func:`replace_folder` may write ``folder``; repair the leftovers of a killed run first.

    Writes nothing else: the check can run before a long simulation.

    Raises:
        KidoError: ``folder`` is not a folder, is a mount point, or is a non-empty folder without
            :data:`MARKER`; or the folder where it would be created is missing or not writable.
    """
    target = Path(folder).resolve()
    try:
        _check(target, str(folder))
    except OSError as error:  # e.g. a folder on the way that may not be read
        raise KidoError(f"{folder}: cannot write the output ({error.strerror or error})") from None


def _check(target: Path, shown: str) -> None:
    if target.exists() or target.parent.is_dir():
        _recover(target)
    if target.exists():
        if not target.is_dir():
            raise KidoError(f"{shown}: cannot write the output: {target} exists and is not a folder")
        if os.path.ismount(target):
            raise KidoError(f"{shown}: cannot replace a mount point; choose a folder inside it as --out")
        if not (target / MARKER).is_file() and any(target.iterdir()):
            raise KidoError(f"{shown}: not empty and not a kido output folder (no {MARKER}): refusing to replace "
                            "it; choose a new or empty folder")
    existing = target.parent
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise KidoError(f"{shown}: cannot create the output folder: {existing} is not a folder")
    if not _writable(existing):
        raise KidoError(f"{shown}: cannot write the output: {existing} is not writable")


def replace_folder(folder: str | PathLike[str], files: Mapping[str, bytes]) -> list[Path]:
    """Replace the output folder ``folder`` by ``files`` (relative paths, sub-folders allowed) and the marker.

    Returns:
        The paths written, in the order of ``files``.

    Raises:
        KidoError: As :func:`check_output_folder`, or a file or the swap could not be written (the folder is
            then as it was, and nothing is left beside it).
    """
    check_output_folder(folder)
    target = Path(folder).resolve()
    created: list[Path] = []
    staging = _sibling(target, _STAGING)
    try:
        _make_parents(target.parent, created)
        _stage(staging, {**files, MARKER: MARKER_TEXT})
        with _signals_held():
            _swap(staging, target)
    except OSError as error:
        raise KidoError(f"{folder}: cannot write the output ({error.strerror or error})") from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        if not target.exists():
            _remove_empty(created)
    return [Path(folder) / name for name in files]


def write_files(folder: str | PathLike[str], files: Mapping[str, bytes]) -> list[Path]:
    """Put ``files`` (plain names, in order) into the existing ``folder``, all or none of them.

    Every file but the last must not exist yet; the last may replace an existing file.

    Returns:
        The paths written, in the order of ``files``.

    Raises:
        KidoError: ``folder`` cannot be written, or one of the new names exists (nothing is written then).
    """
    names = list(files)
    if not names or any(len(PurePosixPath(name).parts) != 1 or name in (".", "..") for name in names):
        raise ValueError(f"write_files takes one or more plain file names, got {names}")
    key = Path(folder).resolve() / names[-1]
    if key.parent.is_dir():
        _recover(key)
    staging = _sibling(key, _STAGING)
    try:
        _stage(staging, files)
        with _signals_held():
            _move_in(staging, key.parent, names)
    except OSError as error:
        raise KidoError(f"{Path(folder) / names[-1]}: cannot write ({error.strerror or error})") from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return [Path(folder) / name for name in names]


# -- staging and committing ------------------------------------------------------------------------------------


def _sibling(target: Path, kind: str) -> Path:
    """A new staging (``tmp``) or old-set (``old``) path beside ``target``, named after this process."""
    return target.with_name(f".{target.name}.kido-{kind}-{os.getpid()}-{secrets.token_hex(4)}")


def _stage(staging: Path, files: Mapping[str, bytes]) -> None:
    """Write every file under the new folder ``staging``, each flushed to disk."""
    staging.mkdir()
    for name, data in files.items():
        path = staging / name
        if PurePosixPath(name).is_absolute() or ".." in PurePosixPath(name).parts:
            raise ValueError(f"output file names are relative paths inside the set, got {name!r}")
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "xb") as stream:  # mode "x" respects the umask, unlike mkstemp's 0600
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())


def _swap(staging: Path, target: Path) -> None:
    """Rename ``target`` (if any) aside, ``staging`` to ``target``, then remove the old set; undone on failure."""
    old = _sibling(target, _OLD) if target.exists() else None
    if old is not None:
        os.rename(target, old)
    try:
        os.rename(staging, target)
    except BaseException:
        if old is not None:
            os.rename(old, target)
        raise
    _sync_folder(target.parent)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _move_in(staging: Path, folder: Path, names: list[str]) -> None:
    """Rename the staged files into ``folder``, the last one over any existing file; undone on failure."""
    moved: list[Path] = []
    try:
        for name in names[:-1]:
            target = folder / name
            if target.exists() or target.is_symlink():
                raise KidoError(f"{target}: appeared while writing; nothing written")
            os.rename(staging / name, target)
            moved.append(target)
        os.replace(staging / names[-1], folder / names[-1])
    except BaseException:
        for path in moved:
            path.unlink(missing_ok=True)
        raise
    _sync_folder(folder)


@contextmanager
def _signals_held() -> Iterator[None]:
    """Hold :data:`HELD_SIGNALS` back for the block: one that comes during it takes effect just after it
    (Ctrl-C: KeyboardInterrupt; SIGTERM, SIGHUP: the process ends), as if it had come then."""
    if threading.current_thread() is not threading.main_thread():
        yield  # Python runs signal handlers on the main thread only: nothing interrupts this one
        return
    received: list[int] = []
    previous = {number: signal.signal(number, lambda signum, frame: received.append(signum))
                for number in HELD_SIGNALS}
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, signal.SIG_DFL if handler is None else handler)  # None: set outside Python
        for number in dict.fromkeys(received):
            signal.raise_signal(number)  # to the restored handler


# -- leftovers of killed runs ----------------------------------------------------------------------------------


def clear_leftovers(target: str | PathLike[str], *, wait_s: float = 0.0) -> None:
    """Repair what ended writers left beside the output folder ``target`` (as every write to it does first),
    waiting up to ``wait_s`` [s] for writers still running to end: e.g. the processes of cancelled Ray tasks,
    killed while they wrote, which may take a moment to go.

    Raises:
        KidoError: The leftovers cannot be read or moved.
    """
    target = Path(target)
    deadline = time.monotonic() + wait_s
    while _recover(target) and time.monotonic() < deadline:
        time.sleep(0.05)


def _leftovers(target: Path) -> list[tuple[Path, str, int]]:
    """The staging and old-set folders beside ``target``: (path, kind, process id of their writer)."""
    pattern = re.compile(rf"\.{re.escape(target.name)}\.kido-({_STAGING}|{_OLD})-(\d+)-[0-9a-f]{{8}}")
    return [(path, match.group(1), int(match.group(2))) for path in target.parent.iterdir()
            if (match := pattern.fullmatch(path.name))]


def _recover(target: Path) -> bool:
    """Remove the staging and old-set folders a dead process left beside ``target``; restore an old set if
    ``target`` is missing (the process died between the two renames of a swap). Returns whether folders of
    writers still running remain.

    Raises:
        KidoError: The leftovers cannot be read or moved.
    """
    try:
        leftovers = _leftovers(target)
        found = [(path, kind) for path, kind, pid in leftovers if not _alive(pid)]
        for path, kind in sorted(found, key=lambda item: item[0].stat().st_mtime, reverse=True):
            if kind == _OLD and not target.exists():
                os.rename(path, target)  # the newest old set is the state before the interrupted swap
            else:
                shutil.rmtree(path, ignore_errors=True)
        return len(found) < len(leftovers)
    except OSError as error:
        raise KidoError(f"{target}: cannot clear up after an interrupted run ({error.strerror or error})") from None


def _alive(pid: int) -> bool:
    """Whether process ``pid`` may still be running (this one counts as running: it may be writing)."""
    if pid == os.getpid() or os.name != "posix":  # os.kill(pid, 0) would end the process on Windows
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # another user's process
    return not _zombie(pid)


def _zombie(pid: int) -> bool:
    """Whether ``pid`` has ended but not been reaped (Linux: ``/proc/<pid>/stat`` state Z): a killed writer whose
    parent (e.g. a shut-down Ray raylet) is gone, in a container whose init does not reap."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rfind(")") + 2:].startswith("Z")  # the state follows the command name in parentheses


# -- folders ---------------------------------------------------------------------------------------------------


def _writable(folder: Path) -> bool:
    """Whether a folder can be made in ``folder``: probed (permission bits do not bind root, and read-only
    mounts ignore them), and the probe removed at once."""
    probe = folder / f".kido-probe-{os.getpid()}-{secrets.token_hex(4)}"
    try:
        probe.mkdir()
    except OSError:
        return False
    probe.rmdir()
    return True


def _make_parents(folder: Path, created: list[Path]) -> None:
    """Create ``folder`` and the missing folders above it, appending each to ``created`` (outermost first)."""
    missing = []
    while not folder.exists():
        missing.append(folder)
        folder = folder.parent
    for path in reversed(missing):
        path.mkdir()
        created.append(path)


def _remove_empty(folders: list[Path]) -> None:
    for folder in reversed(folders):
        try:
            folder.rmdir()
        except OSError:
            return


def _sync_folder(folder: Path) -> None:
    """Flush a folder's entries (the renames) to disk, where the platform allows it."""
    try:
        descriptor = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(descriptor)
    except OSError:
        pass
    finally:
        os.close(descriptor)
