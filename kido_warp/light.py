"""Light evaluation: the one host owner of "luminaires × measuring points → lux".

A :class:`LightEvaluator` holds a device scene and the kernels its ``Features`` need, and offers the three
things every client (the progressive :class:`~kido_warp.simulation.Simulation`, the viewer's relighting and the
optimiser's differentiable model) is made of:

* the **direct pass**: the exact direct irradiance of every luminaire, or of one, at the measuring points;
* **recorded paths** (:class:`~kido_warp.indirect.PathCache`) and their evaluation: the mean indirect light of
  all luminaires (differentiable inside a ``wp.Tape``) or one luminaire's share of every per-sample estimate;
* the assembly of a :class:`~kido_warp.result.SimulationResult` from direct light and running indirect sums,
  with the per-surface errors that path reuse requires.

The progressive tracer (:class:`~kido_warp.indirect.IndirectTracer`) and the recorded paths share the
evaluator's reuse tiles. On the CPU, Warp runs one launch on one thread: :meth:`LightEvaluator.over_points`
splits a point range into chunks launched from a thread pool (``wp.launch`` releases the GIL), each chunk
writing only its own rows; :meth:`LightEvaluator.ranges` and :meth:`LightEvaluator.in_parallel` are the same
split for other work (the optimiser's chunked Tape: each chunk its own outputs and gradient arrays).
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import warp as wp
from numpy.typing import NDArray

from kido_warp.device_scene import DeviceScene
from kido_warp.indirect import IndirectTracer, PathCache, ReuseTiles
from kido_warp.kernels.direct import make_direct_kernel
from kido_warp.kernels.trace import TraceOptions
from kido_warp.result import SimulationResult, mean_and_stderr
from kido_warp.types import LuminaireTable


@functools.cache
def _cpu_pool() -> ThreadPoolExecutor:
    """One process-wide pool with a thread per core, shared by every CPU evaluation."""
    return ThreadPoolExecutor(os.cpu_count() or 1, thread_name_prefix="kido-cpu")


class LightEvaluator:
    """Luminaires × measuring points → illuminance [lx] on one device scene, for its current ``Features``.

    Build a new evaluator when the scene's ``features`` change (its kernels are specialised on them).

    Args:
        device_scene: The scene on its device; the luminaire table is read as it stands at every call.
        bounces: Maximum diffuse reflections per path (0: direct light only).
        seed: Random seed of the paths.
        options: Path sampling strategy (the defaults are the measured best).
        chunks: CPU only: how many chunks of points (:meth:`over_points`) or of recorded vertices (:meth:`ranges`,
            :meth:`in_parallel`) run in parallel (default: one per core).

    Attributes:
        scene: The device scene.
        features: The ``Features`` the kernels were made for.
        tiles: The reuse tiles shared by the tracer and the recorded paths (None without indirect light).
    """

    def __init__(self, device_scene: DeviceScene, *, bounces: int, seed: int,
                 options: TraceOptions = TraceOptions(), chunks: int | None = None) -> None:
        self.scene = device_scene
        self.features = device_scene.features
        self.bounces, self.seed, self.options = int(bounces), int(seed), options
        self._cpu = wp.get_device(device_scene.device).is_cpu
        self._chunks = (max(1, int(chunks)) if chunks is not None else os.cpu_count() or 1) if self._cpu else 1
        self.tiles = ReuseTiles(device_scene, options.tile_size) if self.indirect else None
        self._direct = make_direct_kernel(self.features)

    @property
    def indirect(self) -> bool:
        """Whether the scene has indirect light to trace (some reflectance > 0, bounces > 0, a luminaire)."""
        return self.features.indirect and self.bounces > 0

    @property
    def effects(self) -> dict[str, bool]:
        """Effects computed: direct, occlusion, indirect, spectral (results.json ``effects``)."""
        f = self.features
        return {"direct": True, "occlusion": f.occlusion, "indirect": self.indirect, "spectral": f.spectral}

    def compile(self) -> None:
        """Load (compile, or read from the kernel cache) the direct kernel now."""
        wp.load_module(self._direct.module, device=self.scene.device)

    def tracer(self) -> IndirectTracer:
        """A progressive tracer of this scene's paths, on the evaluator's tiles (needs indirect light)."""
        return IndirectTracer(self.scene, bounces=self.bounces, seed=self.seed, options=self.options,
                              tiles=self.tiles)

    def record_paths(self, samples: int) -> PathCache | None:
        """The first ``samples`` paths of every point, recorded (None when there is no indirect light)."""
        if not self.indirect:
            return None
        return PathCache(self.scene, bounces=self.bounces, seed=self.seed, samples=samples, options=self.options,
                         tiles=self.tiles)

    def ranges(self, count: int) -> list[tuple[int, int]]:
        """The evaluator's chunks of ``count`` items (points, path vertices): [start, stop) ranges, one per chunk
        (CPU: one per core; elsewhere one), in order, some empty when ``count`` is smaller than the chunks."""
        cuts = np.linspace(0, count, self._chunks + 1).astype(int)
        return [(int(a), int(b)) for a, b in zip(cuts[:-1], cuts[1:], strict=True)]

    def in_parallel(self, tasks: list[Callable[[], None]]) -> None:
        """Run the tasks, concurrently on the CPU (``wp.launch`` releases the GIL; one after another elsewhere);
        returns when they are done.

        Concurrent tasks must not share an output (CPU atomics are a plain read-modify-write). CUDA launches are
        asynchronous (the tasks' launches queue back to back): the device is synchronised once at the end, so that
        timings measure the work itself.
        """
        if len(tasks) <= 1 or not self._cpu:
            for task in tasks:
                task()
        else:
            for future in [_cpu_pool().submit(task) for task in tasks]:
                future.result()
        wp.synchronize_device(self.scene.device)

    def over_points(self, launch: Callable[[int, int], None]) -> None:
        """Run ``launch(start, stop)`` over the point ranges, concurrently on the CPU; returns when the work is done."""
        self.in_parallel([functools.partial(launch, a, b) for a, b in self.ranges(self.scene.point_count) if b > a])

    def direct(self, e_out: wp.array, *, luminaire: int | None = None, luminaires: LuminaireTable | None = None,
               rows: tuple[int, int] | None = None) -> None:
        """Write the direct irradiance (vec3 per point, channel convention of ``kido_warp.types``) of every
        luminaire, or of ``luminaire`` alone, into ``e_out`` [point_count]. Differentiable inside a ``wp.Tape``.

        ``luminaires`` replaces the scene's table (e.g. a copy with its own gradient arrays); ``rows`` = (start,
        stop) computes those points only, in one launch on the calling thread (None: every point, in chunks).
        """
        ds = self.scene
        table = ds.luminaires if luminaires is None else luminaires
        first, stop = (0, int(table.count)) if luminaire is None else (int(luminaire), int(luminaire) + 1)

        def launch(a: int, b: int) -> None:
            wp.launch(self._direct, dim=b - a, inputs=[ds.geometry, table, first, stop, ds.points[a:b],
                                                       ds.normals[a:b]], outputs=[e_out[a:b]], device=ds.device)

        if rows is None:
            self.over_points(launch)
        elif rows[1] > rows[0]:
            launch(*rows)

    def direct_lux(self) -> NDArray[np.float64]:
        """Direct illuminance of every luminaire at every point [lx] (maintained), float64."""
        e = wp.zeros(self.scene.point_count, dtype=wp.vec3, device=self.scene.device)
        self.direct(e)
        return self.scene.to_lux(e)

    def result(self, e_direct: NDArray[np.float64], indirect_sum: NDArray[np.float64] | None,
               indirect_sumsq: NDArray[np.float64] | None, samples: int, *, time_s: float = 0.0,
               compile_s: float = 0.0) -> SimulationResult:
        """The result of direct light plus ``samples`` indirect samples per point given by their running sums.

        Args:
            e_direct: Direct illuminance per point [lx], float64 (copied).
            indirect_sum: Sum of the per-sample indirect estimates per point [lx] (None with ``samples`` 0).
            indirect_sumsq: Sum of their squares [lx²].
            samples: Indirect samples per point behind the sums.
            time_s: Simulation time so far [s].
            compile_s: Kernel compile/load time [s].
        """
        n = self.scene.point_count
        if samples > 0:
            e_indirect, stderr = mean_and_stderr(indirect_sum, indirect_sumsq, samples)
        else:
            e_indirect, stderr = np.zeros(n), np.zeros(n)
        surface_stderr = None
        if self.tiles is not None:  # points of a reuse tile share paths: surface errors add up tile by tile
            offsets = self.scene.offsets
            surface_stderr = np.array([self.tiles.surface_stderr(stderr, slice(int(a), int(b)))
                                       for a, b in zip(offsets[:-1], offsets[1:], strict=True)])
        e_direct = np.array(e_direct, dtype=np.float64)
        return SimulationResult(E_lux=e_direct + e_indirect, stderr_lux=stderr, E_direct_lux=e_direct,
                                offsets=self.scene.offsets.copy(), samples=int(samples), bounces=self.bounces,
                                seed=self.seed, device=self.scene.device, time_s=time_s, compile_s=compile_s,
                                effects=self.effects, surface_stderr_lux=surface_stderr)
