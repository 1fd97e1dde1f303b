"""Indirect illuminance on the measuring points: host launchers of the backward path tracer.

Two ways to run the same paths (``kido_warp.kernels.trace``):

* :class:`IndirectTracer` adds independent per-sample estimates (and their squares) into running float64
  sums, for the progressive :class:`~kido_warp.simulation.Simulation`; forward only, fast.
* :class:`PathCache` traces a fixed set of paths once, keeps their vertices, and evaluates the luminaire terms
  on them in a differentiable kernel: gradients w.r.t. luminaire position, rotation and dimming are exact for
  those paths, and a moved luminaire is re-evaluated without tracing again.

Points are grouped into small spatially compact tiles (:func:`reuse_tiles`) whose points share their paths'
first vertices (see ``kido_warp.kernels.trace``). Sample k of a point depends only on the seed, k and the
points of its tile, so any split of the points into chunks (each chunk its own rows, as a CPU thread pool
does) or of the samples into batches gives the same per-sample estimates, and chunked sums are bitwise the
same as from one launch. Samples k ≠ k' are independent, so per-point standard errors from the running sums
are valid; points of one tile are correlated (see :func:`surface_stderr`).
"""

from __future__ import annotations

import numpy as np
import warp as wp
from numpy.typing import NDArray

from kido_warp.device_scene import DeviceScene
from kido_warp.kernels.light_tree import select_at_vertices
from kido_warp.kernels.trace import (
    TraceOptions,
    add_contributions,
    make_fused_kernel,
    make_path_evaluation_kernel,
    make_record_kernel,
    make_sample_kernel,
    tile_vector,
    visibility_slots,
)
from kido_warp.types import LuminaireTable

MAX_BOUNCES = 1000
"""Largest accepted bounce cap. Russian roulette ends paths long before (≤ 20 vertices on average)."""
CUDA_BUFFER_BYTES = 1 << 28
"""Largest per-launch buffer of reuse densities and scales on CUDA (points × (tile size + 1) × 4 B per sample):
the samples of a batch are traced in launches of as many samples as fit (256 MiB; 9 samples of the 213k-point
office)."""
VERTEX_BYTES = 3 * 12 + 4
"""Device memory per recorded path vertex [B]: position, normal, throughput (vec3 each) and path (int32)."""
SELECTION_BYTES = 3 * 4
"""More per vertex with light selection [B]: its uniform, selected luminaire and selection probability."""


def _check_bounces(bounces: int) -> int:
    if not 0 <= bounces <= MAX_BOUNCES:
        raise ValueError(f"bounces must lie in 0..{MAX_BOUNCES}, got {bounces}")
    return int(bounces)


def reuse_tiles(points: NDArray[np.float64], offsets: NDArray[np.int64],
                size: int) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
    """Group the points of each surface into spatially compact tiles of at most ``size`` points.

    Each surface's points are split recursively at the median of their widest coordinate (a k-d tree with
    leaves of ``size`` points, left parts a multiple of ``size``), so tiles work for any layout (grids,
    cylinders, single points). Tiles never span two surfaces and are sorted by their first row.

    Args:
        points: Measuring points [m], shape [point_count, 3].
        offsets: Surface start rows plus the total, shape [surface_count + 1].
        size: Most points per tile, ≥ 1.

    Returns:
        ``(bounds, members)``: tile t holds the rows ``members[bounds[t] : bounds[t + 1]]`` (ascending);
        ``bounds`` has shape [tile_count + 1], ``members`` is a permutation of all rows.
    """
    points = np.asarray(points, dtype=np.float64)
    if size == 1:  # no reuse: every point is its own tile (skips a recursion with one leaf per point)
        rows = np.arange(len(points), dtype=np.int32)
        return np.arange(len(points) + 1, dtype=np.int32), rows

    def split(rows: NDArray[np.int64]) -> list[NDArray[np.int64]]:
        if len(rows) <= size:
            return [np.sort(rows)]
        coords = points[rows]
        axis = int(np.argmax(np.ptp(coords, axis=0)))
        ordered = rows[np.argsort(coords[:, axis], kind="stable")]
        half = size * -(-len(rows) // (2 * size))
        return split(ordered[:half]) + split(ordered[half:])

    tiles = [t for a, b in zip(offsets[:-1], offsets[1:], strict=True) if b > a
             for t in split(np.arange(a, b, dtype=np.int64))]
    tiles.sort(key=lambda t: int(t[0]))
    bounds = np.concatenate([[0], np.cumsum([len(t) for t in tiles])]).astype(np.int32)
    members = np.concatenate(tiles).astype(np.int32) if tiles else np.zeros(0, np.int32)
    return bounds, members


def surface_stderr(stderr: NDArray[np.float64], bounds: NDArray[np.int32], members: NDArray[np.int32],
                   rows: slice) -> float:
    """Standard error of the mean over ``rows`` [lx], an upper bound valid with path reuse.

    Points of one tile share paths and may be fully correlated, so their errors add linearly within a tile
    (Cauchy–Schwarz; exact when reuse is complete) and in quadrature across tiles (independent). Tiles are
    clipped to ``rows``.
    """
    tile = np.repeat(np.arange(len(bounds) - 1), np.diff(bounds))
    inside = (members >= rows.start) & (members < rows.stop)
    per_tile = np.bincount(tile[inside], weights=stderr[members[inside]], minlength=len(bounds) - 1)
    count = int(np.count_nonzero(inside))
    return float(np.sqrt(np.sum(per_tile**2)) / count) if count else 0.0


class ReuseTiles:
    """A scene's reuse tiles (:func:`reuse_tiles`), on the host and on the device.

    Args:
        scene: The scene on its device.
        size: Most points per tile (``TraceOptions.tile_size``).
    """

    def __init__(self, scene: DeviceScene, size: int) -> None:
        self.size = int(size)
        self.bounds, self.members = reuse_tiles(scene.points.numpy(), scene.offsets, size)
        self.count = len(self.bounds) - 1
        first_row = self.members[self.bounds[:-1]] if self.count else np.zeros(0, np.int32)
        last_row = np.maximum.reduceat(self.members, self.bounds[:-1]) if self.count else np.zeros(0, np.int32)
        self.first_row, self.last_row = first_row, last_row
        point_tile = np.empty(len(self.members), np.int32)
        point_tile[self.members] = np.repeat(np.arange(self.count, dtype=np.int32), np.diff(self.bounds))
        device = scene.device
        self.bounds_d = wp.array(self.bounds, dtype=int, device=device)
        self.members_d = wp.array(self.members, dtype=int, device=device)
        self.point_tile_d = wp.array(point_tile, dtype=int, device=device)

    def surface_stderr(self, stderr: NDArray[np.float64], rows: slice) -> float:
        """Standard error [lx] of the mean illuminance over ``rows`` from per-point standard errors ``stderr``
        (a bound valid with path reuse over these tiles; see :func:`surface_stderr`)."""
        return surface_stderr(stderr, self.bounds, self.members, rows)

    def covering(self, start: int, stop: int) -> tuple[int, int]:
        """Range [t0, t1) of tiles (sorted by first row) that holds every tile with a row in [start, stop)."""
        t1 = int(np.searchsorted(self.first_row, stop, side="left"))
        reaching = np.flatnonzero(self.last_row[:t1] >= start)
        return (int(reaching[0]), t1) if len(reaching) else (t1, t1)


class IndirectTracer:
    """Per-sample estimates of the indirect illuminance [lx]: light reflected at least once before a point.

    ``bounces = D`` counts the diffuse reflections a path may have (the vertices where next-event estimation
    happens); Russian roulette may end it earlier, unbiased. With D = 0, or no reflectance anywhere, every
    estimate is 0 and no work is done. A closed room of reflectance 1 keeps all the flux: its exact indirect
    illuminance grows without bound with D (the k-th reflection adds Φ/A on average). Estimates stay finite —
    roulette survival is at most ``RR_MAX_SURVIVAL``, so paths average ≤ 20 vertices — and are unbiased for
    the D-term sum, but their variance grows like 0.95^−D: such a result measures the cap, not the room.

    Args:
        device_scene: The scene on its device (points, geometry, luminaires, features).
        bounces: Maximum number of diffuse reflections on a path, 0 … ``MAX_BOUNCES``.
        seed: Random seed; the same seed gives the same estimates on the same device.
        options: Sampling strategy (the defaults are the measured best; other values are for benchmarks).
        per_path: Launch one thread per path plus a reduction (True) or one thread per tile (False); the
            estimates are the same. None: per path on CUDA (parallel enough for small scenes too), per tile on
            the CPU (a launch runs its threads one after another; a tile's data stays in cache).
        tiles: The scene's reuse tiles for ``options.tile_size`` (made here when None).
    """

    def __init__(self, device_scene: DeviceScene, *, bounces: int, seed: int,
                 options: TraceOptions = TraceOptions(), per_path: bool | None = None,
                 tiles: ReuseTiles | None = None) -> None:
        self.scene = device_scene
        self.bounces = _check_bounces(bounces)
        self.seed = int(seed)
        self.options = options
        self.per_path = wp.get_device(device_scene.device).is_cuda if per_path is None else bool(per_path)
        self.tiles = _tiles_for(device_scene, options, tiles)

    @property
    def active(self) -> bool:
        """Whether there is indirect light to trace (some reflectance > 0 and bounces > 0)."""
        return self.bounces > 0 and self.scene.features.indirect

    def compile(self) -> None:
        """Load (compile, or read from the kernel cache) the kernels for this scene's features now."""
        if self.active:
            wp.force_load(device=self.scene.device, modules=[k.module for k in self._kernels()])

    def _kernels(self) -> list[wp.Kernel]:
        """The kernels :meth:`accumulate` launches (see ``per_path``)."""
        features = self.scene.features
        if self.per_path:
            return [make_sample_kernel(features, self.options), add_contributions]
        return [make_fused_kernel(features, self.options)]

    def accumulate(self, first_sample: int, samples: int, start: int, stop: int, sum_out: wp.array,
                   sumsq_out: wp.array) -> None:
        """Add ``samples`` estimates per point, samples ``first_sample …``, for points [start, stop).

        Args:
            first_sample: Index of the first sample (continue a progressive run where the last batch ended).
            samples: Number of samples per point, ≥ 0.
            start, stop: Row range of the flat point array.
            sum_out: Running sum of the estimates [lx], float64, shape [point_count], on the scene's device;
                rows [start, stop) are increased.
            sumsq_out: Running sum of their squares [lx²], like ``sum_out``.
        """
        if stop <= start or samples <= 0 or not self.active:
            return
        if not 0 <= start < stop <= self.scene.point_count:
            raise ValueError(f"point range [{start}, {stop}) outside 0..{self.scene.point_count}")
        scene, device, tiles = self.scene, self.scene.device, self.tiles
        t0, t1 = tiles.covering(start, stop)
        common = [scene.geometry, scene.luminaires, scene.light_tree, scene.points, scene.normals, tiles.bounds_d,
                  tiles.members_d, self.seed, self.bounces]
        kernels = self._kernels()
        if len(kernels) == 1:
            wp.launch(kernels[0], dim=t1 - t0, inputs=[*common, int(first_sample), int(samples), t0, int(start),
                                                       int(stop)], outputs=[sum_out, sumsq_out], device=device)
            return
        q0, q1 = int(tiles.bounds[t0]), int(tiles.bounds[t1])
        size = self.options.tile_size
        per_launch = max(1, min(samples, CUDA_BUFFER_BYTES // ((q1 - q0) * (size + 1) * 4)))
        density = wp.empty((per_launch, q1 - q0, size), dtype=float, device=device)
        scale = wp.empty((per_launch, q1 - q0), dtype=float, device=device)
        for offset in range(0, samples, per_launch):
            n = min(per_launch, samples - offset)
            wp.launch(kernels[0], dim=(n, t1 - t0, size), inputs=[*common, int(first_sample) + offset, t0],
                      outputs=[density, scale], device=device)
            wp.launch(kernels[1], dim=q1 - q0, inputs=[tiles.bounds_d, tiles.members_d, tiles.point_tile_d,
                                                      density[:n], scale[:n], q0, int(start), int(stop)],
                      outputs=[sum_out, sumsq_out], device=device)


class PathCache:
    """A fixed set of paths (samples 0 … ``samples`` − 1 of every point), recorded for re-evaluation.

    The paths and reuse weights are exactly those of :class:`IndirectTracer` with the same seed, bounces and
    options, so :meth:`evaluate` gives the tracer's mean to float32 rounding. Memory: ``VERTEX_BYTES``
    (40 B) per vertex plus 4 B × tile size per path (its reuse weights; ``nbytes`` is the actual figure), and
    8 B per path more while recording, and ``SELECTION_BYTES`` per vertex with light selection. Roulette keeps
    a path to about ``rr_start`` + ρ/(1 − ρ) vertices in a room of mean reflectance ρ (S2: 4.2 per path on
    average; 16 spp on its 8,192 points take 37 MiB).

    With ``features.light_selection`` every vertex also keeps the luminaire drawn for it and its probability
    (:meth:`select`, made at recording for the poses then): :meth:`evaluate` uses that fixed selection, so the
    recorded estimate is a smooth function of the poses and its Tape gradient is exact for it; it stays unbiased
    for any poses (every luminaire keeps a positive probability) but gets noisier as they move away from those
    the selection was drawn for, until :meth:`select` draws it again.

    Args:
        device_scene: The scene on its device.
        bounces: Maximum number of diffuse reflections on a path.
        seed: Random seed.
        samples: Paths per point.
        options: Sampling strategy, as for :class:`IndirectTracer`.
        tiles: The scene's reuse tiles for ``options.tile_size`` (made here when None).
    """

    def __init__(self, device_scene: DeviceScene, *, bounces: int, seed: int, samples: int,
                 options: TraceOptions = TraceOptions(), tiles: ReuseTiles | None = None) -> None:
        if samples <= 0:
            raise ValueError(f"samples must be positive, got {samples}")
        self.scene = device_scene
        self.bounces = _check_bounces(bounces)
        self.samples = int(samples)
        self.options = options
        self.tiles = _tiles_for(device_scene, options, tiles)
        device = device_scene.device
        active = self.bounces > 0 and device_scene.features.indirect
        paths = device_scene.point_count * self.samples if active else 0
        counts = wp.zeros(max(paths, 1), dtype=int, device=device)
        start = wp.zeros(max(paths, 1), dtype=int, device=device)
        self.path_weights = wp.zeros(paths, dtype=tile_vector(options), device=device)
        args = [device_scene.geometry, device_scene.points, device_scene.normals, self.tiles.bounds_d,
                self.tiles.members_d, int(seed), self.bounces, self.samples, start]
        dim = (self.tiles.count, options.tile_size, self.samples)
        no_vec3 = wp.empty(0, dtype=wp.vec3, device=device)
        if paths:
            wp.launch(make_record_kernel(device_scene.features, options, False), dim=dim, inputs=args,
                      outputs=[counts, self.path_weights, no_vec3, no_vec3, no_vec3,
                               wp.empty(0, dtype=int, device=device), wp.empty(0, dtype=float, device=device)],
                      device=device)
            wp.utils.array_scan(counts, start, inclusive=False)
        total = int(start.numpy()[-1] + counts.numpy()[-1]) if paths else 0
        self.vertex_pos = wp.empty(total, dtype=wp.vec3, device=device)
        self.vertex_normal = wp.empty(total, dtype=wp.vec3, device=device)
        self.vertex_throughput = wp.empty(total, dtype=wp.vec3, device=device)
        self.vertex_path = wp.empty(total, dtype=int, device=device)
        selection = total if device_scene.features.light_selection else 1  # dummies without selection
        self.vertex_uniform = wp.zeros(selection, dtype=float, device=device)
        self.vertex_light = wp.full(selection, -1, dtype=int, device=device)
        self.vertex_pdf = wp.zeros(selection, dtype=float, device=device)
        if total:
            wp.launch(make_record_kernel(device_scene.features, options, True), dim=dim, inputs=args,
                      outputs=[counts, self.path_weights, self.vertex_pos, self.vertex_normal,
                               self.vertex_throughput, self.vertex_path, self.vertex_uniform], device=device)
        self.select()

    def select(self) -> None:
        """Draw every vertex's luminaire from the scene's light tree as it stands now (with light selection; the
        same uniforms, so for unchanged poses the same choice as the progressive tracer)."""
        if self.scene.features.light_selection and self.vertex_count:
            wp.launch(select_at_vertices, dim=self.vertex_count,
                      inputs=[self.scene.light_tree, self.vertex_pos, self.vertex_normal, self.vertex_uniform],
                      outputs=[self.vertex_light, self.vertex_pdf], device=self.scene.device)

    @property
    def vertex_count(self) -> int:
        """Number of recorded vertices (next-event estimations per evaluation)."""
        return int(self.vertex_pos.shape[0])

    @property
    def nbytes(self) -> int:
        """Device memory held by the recorded paths [B]."""
        per_vertex = VERTEX_BYTES + (SELECTION_BYTES if self.scene.features.light_selection else 0)
        return self.vertex_count * per_vertex + self.path_weights.shape[0] * 4 * self.options.tile_size

    def visibility_slots(self, first: int = 0, stop: int | None = None) -> int:
        """Shadow-ray answers per vertex that :meth:`evaluate` records in ``seen`` for luminaires ``first … stop − 1``
        (default: all): the luminaires evaluated at a vertex (with light selection: the directional ones + 1)."""
        scene = self.scene
        stop = int(scene.luminaires.count) if stop is None else stop
        return visibility_slots(scene.features, first, stop, int(scene.light_tree.directional_count))

    def evaluate(self, e_out: wp.array, luminaires: LuminaireTable | None = None, *,
                 luminaire: int | None = None, differentiable: bool = True,
                 vertices: tuple[int, int] | None = None, seen: wp.array | None = None,
                 tape: wp.Tape | None = None) -> None:
        """Add the recorded paths' indirect illuminance [lx] into ``e_out`` (float32).

        With ``luminaire`` None: the mean over samples of every luminaire's light, ``e_out`` of shape
        [point_count]; launch it inside a ``wp.Tape`` to get gradients w.r.t. the luminaire arrays (created with
        ``requires_grad``). With ``luminaire = l``: luminaire l's share of every per-sample estimate, ``e_out`` of
        shape [samples × point_count] (sample k's estimate of point p at row ``k * point_count + p``).
        ``luminaires`` defaults to the scene's table (evaluated as it is now); ``differentiable`` False uses the
        forward-only build of the kernel. ``vertices`` = (start, stop) evaluates those recorded vertices only (a
        chunk: chunks of one ``e_out`` race on the CPU, each needs its own ``e_out``, summed afterwards).

        ``seen`` (uint8, at least :meth:`visibility_slots` entries per evaluated vertex) with ``tape``: for a Tape's
        backward pass without BVH queries. The light is computed by a launch that traces the shadow rays once and
        writes their answers into ``seen``, recorded on no Tape; ``tape`` records for its backward pass the
        differentiable launch that reads them instead (not run: its values are the same), whether or not it is
        the active Tape. Without occlusion (nothing to record) ``tape`` records the plain differentiable launch.
        """
        v0, v1 = (0, self.vertex_count) if vertices is None else vertices
        if v1 <= v0:
            return
        rows = slice(v0, v1)
        selected = slice(v0, v1) if self.scene.features.light_selection else slice(None)  # else 1-entry dummies
        scene, tiles = self.scene, self.tiles
        count = int(scene.luminaires.count)
        first, stop = (0, count) if luminaire is None else (int(luminaire), int(luminaire) + 1)
        stride, weight = (0, 1.0 / self.samples) if luminaire is None else (scene.point_count, 1.0)
        table = luminaires if luminaires is not None else scene.luminaires
        if (seen is None) != (tape is None):
            raise ValueError("seen and tape come together")
        recorded = tape is not None and scene.features.occlusion
        slots = self.visibility_slots(first, stop) if recorded else 0
        if recorded and seen.shape[0] < (v1 - v0) * slots:
            raise ValueError(f"seen has {seen.shape[0]} entries, {(v1 - v0) * slots} needed")
        if not recorded:
            seen = wp.empty(0, dtype=wp.uint8, device=scene.device)
        inputs = [scene.geometry, table, scene.light_tree, first, stop, tiles.bounds_d, tiles.members_d,
                  tiles.point_tile_d, self.path_weights, self.vertex_pos[rows], self.vertex_normal[rows],
                  self.vertex_throughput[rows], self.vertex_path[rows], self.vertex_light[selected],
                  self.vertex_pdf[selected], seen, slots, self.samples, stride, weight]
        if tape is None:  # recorded as usual by an active Tape
            wp.launch(make_path_evaluation_kernel(scene.features, self.options, differentiable), dim=v1 - v0,
                      inputs=inputs, outputs=[e_out], device=scene.device)
            return
        run = make_path_evaluation_kernel(scene.features, self.options, not recorded, "record" if recorded else "trace")
        wp.launch(run, dim=v1 - v0, inputs=inputs, outputs=[e_out], device=scene.device, record_tape=False)
        taped = make_path_evaluation_kernel(scene.features, self.options, True, "read" if recorded else "trace")
        tape.record_launch(taped, v1 - v0, 0, inputs, [e_out], scene.device)  # wp.launch's block size


def _tiles_for(scene: DeviceScene, options: TraceOptions, tiles: ReuseTiles | None) -> ReuseTiles:
    """``tiles`` checked against ``options.tile_size``, or the scene's tiles for that size."""
    if tiles is None:
        return ReuseTiles(scene, options.tile_size)
    if tiles.size != options.tile_size:
        raise ValueError(f"tiles of {tiles.size} points given for a tile size of {options.tile_size}")
    return tiles
