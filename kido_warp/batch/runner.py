"""Run a batch's scenes as Ray tasks: skip complete ones, retry failures, collect outcomes, write the summary.

Ray is started in-process (a local cluster of this machine's cores) unless it is running already or an
``address`` is given (``"auto"``: the cluster this machine belongs to; ``HOST:PORT``: that head node). Each scene
is one task of one CPU and ``gpus_per_task`` GPUs; its worker writes ``DIR/<scene>/`` itself (on a cluster of
several machines ``DIR`` must be a folder every node sees, e.g. NFS). A task whose worker dies, or that raises
anything but a bad-input error, is retried ``retries`` times, then reported failed. Ctrl-C ends the tasks still
running (a cluster this process started is shut down; on a joined one they are cancelled), whose partial output
is never renamed in (the next run clears it), and still writes the summary of the scenes that finished.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from contextlib import suppress
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from kido_warp.batch.inputs import SceneJob
from kido_warp.batch.resume import result_surfaces
from kido_warp.batch.summary import SceneOutcome, write_summary
from kido_warp.batch.task import run_scene
from kido_warp.errors import KidoError, printable
from kido_warp.output_set import clear_leftovers

BATCH_MARKER = ".kido-batch"
"""Marker file of a batch folder: a non-empty ``DIR`` without it (and not made by kido) is refused."""
TASK_NAME = "kido_scene"
"""Ray name of the scene tasks (a busy worker's process title is ``ray::kido_scene``)."""
STOPPED = "the batch stopped before the scene finished"
CANCELLED_WRITER_WAIT_S = 10.0
"""Longest wait [s], after Ctrl-C, for the cancelled tasks' processes to end so that the staging folders they
were writing can be removed (Ray kills them with the cluster; the summary is written after). Only on this
machine's cluster: on a joined one a writer's process id may be another node's, and the next run clears them."""
Report = Callable[[SceneOutcome], None]
"""Called on the driver as each scene ends (also for the skipped ones, first)."""


@dataclass(frozen=True)
class Cluster:
    """Where and how the tasks run.

    Attributes:
        address: None: a local cluster started in-process (or the Ray instance this process already runs);
            "auto" or "HOST:PORT": join that cluster.
        gpus_per_task: GPUs each task requests; None: 1 if the cluster has GPUs, else 0.
        retries: How often a failed or killed task is retried before it is reported failed.
        cpus: CPUs of the local cluster (None: all cores); ignored when joining a cluster.
    """

    address: str | None = None
    gpus_per_task: float | None = None
    retries: int = 2
    cpus: int | None = None

    def __post_init__(self) -> None:
        if self.retries < 0:
            raise KidoError(f"--retries must be 0 or more, got {self.retries}")
        if self.gpus_per_task is not None and not (0 <= self.gpus_per_task < float("inf")):
            raise KidoError(f"--gpus-per-task must be 0 or more, got {self.gpus_per_task}")
        if self.cpus is not None and self.cpus < 1:
            raise KidoError(f"--cpus must be at least 1, got {self.cpus}")


def prepare_folder(out: Path) -> None:
    """Create the batch folder ``out`` (with its marker), or accept an earlier batch folder or an empty one.

    Raises:
        KidoError: ``out`` is a file, or a non-empty folder without :data:`BATCH_MARKER`, or cannot be written.
    """
    try:
        if out.exists() and not out.is_dir():
            raise KidoError(f"{out}: cannot write the batch: it exists and is not a folder")
        if out.is_dir() and not (out / BATCH_MARKER).is_file() and any(out.iterdir()):
            raise KidoError(f"{out}: not empty and not a kido batch folder (no {BATCH_MARKER}): choose a new or "
                            "empty folder")
        out.mkdir(parents=True, exist_ok=True)
        (out / BATCH_MARKER).write_bytes(b"This folder holds a kido batch: one kido output folder per scene.\n")
    except OSError as error:
        raise KidoError(f"{out}: cannot write the batch ({error.strerror or error})") from None


def run_jobs(jobs: Sequence[SceneJob], out: Path, cluster: Cluster = Cluster(), *,
             report: Report | None = None) -> list[SceneOutcome]:
    """Run every job that has no complete result in ``out`` on Ray, write ``out/summary.csv``; the outcomes.

    Raises:
        KidoError: ``out`` cannot be used (:func:`prepare_folder`) or Ray cannot start or be reached.
        KeyboardInterrupt: After the running tasks were cancelled and the summary of the others written.
    """
    out = out.absolute()  # the tasks' working folders are not this one
    prepare_folder(out)
    outcomes: dict[str, SceneOutcome] = {}
    todo = []
    for job in jobs:
        result = result_surfaces(job, out)
        if result is None:
            todo.append(job)
        else:
            _record(outcomes, SceneOutcome(job.name, "skipped", result=result), report)
    try:
        if todo:
            _run_on_ray(todo, out, cluster, outcomes, report)
    finally:
        if cluster.address is None:  # the writers' process ids are this machine's (a joined cluster's need not be)
            deadline = time.monotonic() + CANCELLED_WRITER_WAIT_S  # one wait for all of them
            for job in todo:
                if job.name not in outcomes:  # its task was cancelled (Ctrl-C): it may have died while writing
                    with suppress(KidoError):  # the next write to the folder repairs it anyway
                        clear_leftovers(out / job.name, wait_s=max(deadline - time.monotonic(), 0.0))
        ordered = [outcomes.get(j.name) or _unreported(j, out) for j in jobs]
        write_summary(out, ordered)
    return ordered


def _unreported(job: SceneJob, out: Path) -> SceneOutcome:
    """The outcome of a job that reported none before an interrupt: "done" when its task still finished its
    folder meanwhile (the swap is atomic), else "interrupted"."""
    result = result_surfaces(job, out)
    if result is not None:
        return SceneOutcome(job.name, "done", result=result)
    return SceneOutcome(job.name, "interrupted", reason=STOPPED)


def _run_on_ray(jobs: Sequence[SceneJob], out: Path, cluster: Cluster, outcomes: dict[str, SceneOutcome],
                report: Report | None) -> None:
    ray = _import_ray()
    started = _connect(ray, cluster)
    try:
        gpus = cluster.gpus_per_task
        if gpus is None:
            gpus = 1 if ray.cluster_resources().get("GPU", 0) > 0 else 0
        # max_calls=0: workers are reused, also for GPU tasks (Ray's default for those is a new process each),
        # so that Warp's loaded kernels serve every scene of a worker.
        task = ray.remote(num_cpus=1, num_gpus=gpus, max_retries=cluster.retries, retry_exceptions=True,
                          max_calls=0)(run_scene).options(name=TASK_NAME)
        pending = {task.remote(job, os.fspath(out)): job for job in jobs}
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                job = pending.pop(ready[0])
                _record(outcomes, _outcome(ray, ready[0], job, out, cluster.retries), report)
        except KeyboardInterrupt:
            if not started:  # a cluster this process started is shut down below, which ends its tasks
                _cancel(ray, list(pending))
            raise
    finally:
        if started:
            ray.shutdown()


def _cancel(ray: Any, refs: list[Any]) -> None:
    """Cancel the tasks of ``refs`` that have not finished. Ray's driver may abort when a task is cancelled
    while its reply arrives (ray-project/ray PR #54527, still seen with Ray 2.61), so the finished ones are
    left alone; a cluster this process started is shut down instead, which has no such race."""
    _, running = ray.wait(refs, num_returns=len(refs), timeout=0)
    for ref in running:
        ray.cancel(ref, force=True)


def _outcome(ray: Any, ref: Any, job: SceneJob, out: Path, retries: int) -> SceneOutcome:
    try:
        reason = ray.get(ref)
    except ray.exceptions.RayTaskError as error:  # an unexpected exception, on every attempt
        cause = error.cause if isinstance(error.cause, BaseException) else error
        reason = f"{type(cause).__name__}: {cause} (after {retries + 1} attempts)"
    except ray.exceptions.RayError as error:  # the worker died (killed, out of memory), on every attempt
        reason = f"{type(error).__name__}: the worker died (after {retries + 1} attempts)"
    if reason is None:
        result = result_surfaces(job, out)
        if result is not None:
            return SceneOutcome(job.name, "done", result=result)
        reason = "the task ended but left no complete result"
    return SceneOutcome(job.name, "failed", reason=printable(" ".join(str(reason).split())))


def _record(outcomes: dict[str, SceneOutcome], outcome: SceneOutcome, report: Report | None) -> None:
    """Keep ``outcome`` (first: an interrupt in ``report`` must not lose it), then report it."""
    outcomes[outcome.name] = outcome
    if report is not None:
        report(outcome)


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise KidoError("kido batch needs Ray: pip install 'kido-warp[batch]'") from None
    return ray


def _connect(ray: Any, cluster: Cluster) -> bool:
    """Start or join Ray unless this process already has it; whether this call started it."""
    if ray.is_initialized():
        return False
    local = cluster.address is None
    try:
        ray.init(address=cluster.address, num_cpus=cluster.cpus if local else None, include_dashboard=False,
                 log_to_driver=False, configure_logging=True, logging_level="error")
    except (ConnectionError, RuntimeError, ValueError) as error:
        raise KidoError(f"cannot {'start' if local else 'join'} the Ray cluster"
                        f"{'' if local else ' at ' + str(cluster.address)}: {' '.join(str(error).split())}") from None
    return True

