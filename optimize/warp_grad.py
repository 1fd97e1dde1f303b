"""Illuminance at the measuring points and its gradient w.r.t. every luminaire's pose and dimming: the one
backward driver of the optimiser (JAX, PyTorch and NumPy solvers all come through here).

E(layout) = direct + indirect, both on the device through the light evaluator (``kido_warp.light``): the
direct pass and the evaluation of a fixed set of recorded paths (docs/design.md, Warp: split tracing), launched
inside a ``wp.Tape``. The paths depend on the geometry only, so for the recorded paths the Tape's gradient is
exact (tested against central differences with the same paths). What it leaves out:

* **Shadow edges.** Visibility is a 0/1 factor that Warp does not differentiate (docs/design.md, Warp: visibility): the
  gradient is that of E with the shadow pattern frozen; the boundary term of a shadow edge sweeping over a
  point is missing. Objectives average over many points, where each edge moves only a few, and the final
  verdict comes from a fresh simulation, never from this estimate.
* **Table cells.** The candela table is interpolated bilinearly, so E is only C⁰ in the pose: its derivative
  jumps where a point's direction crosses a table node (docs/design.md, Warp: C0 table).
* **Monte Carlo.** The indirect part is an estimate from ``samples`` paths per point; its gradient is that
  estimate's gradient (unbiased for the gradient of the mean, like the estimate itself).

On the CPU (one thread per launch) the points and the recorded vertices are split into one chunk per core,
launched concurrently; each chunk reads its own copy of the luminaire table's pose arrays, so its backward pass
adds into its own gradient arrays (CPU atomics are a plain read-modify-write), and the chunks' gradients are
added on the host (docs/optimize.md, "Cost of a step"). :func:`forward_together` and :func:`vjp_together`
evaluate several models (the starts of a batched search) in one batch of launches.

The model is valid for every pose: the device scene is ``pose_free`` (its kernels are specialised once on
``Features`` that hold for any pose), so moving a luminaire never needs a recompile.
"""

from __future__ import annotations

import functools
from typing import Protocol

import numpy as np
import warp as wp
from numpy.typing import ArrayLike, NDArray

from kido_warp.defaults import DEFAULT_BOUNCES, DEFAULT_DEVICE, DEFAULT_RECORDED_PATHS
from kido_warp.device_scene import DeviceScene
from kido_warp.light import LightEvaluator
from kido_warp.runtime import resolve_device
from kido_warp.scene.layout import Layout
from kido_warp.scene.model import Scene
from kido_warp.types import LuminaireTable

MAX_VISIBILITY_BYTES = 1 << 28
"""Default cap of :class:`IlluminanceModel`'s shadow-ray answers (256 MiB: 3.4 × 10⁷ vertices of 8 luminaires)."""


class HostFunction(Protocol):
    """A NumPy function with a vector-Jacobian product: what the JAX and PyTorch bridges wrap
    (:class:`IlluminanceModel`, ``problem.LayoutProblem``)."""

    @property
    def output_size(self) -> int:
        """Length of the 1-D result of :meth:`forward`."""

    def forward(self, *inputs: NDArray[np.float64]) -> NDArray[np.float64]:
        """The function's value, shape [output_size]."""

    def vjp(self, inputs: tuple[NDArray[np.float64], ...],
            cotangent: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        """Cotangent [output_size] pulled back to each input (shapes as the inputs)."""


class IlluminanceModel:
    """E [lx] at every measuring point as a differentiable function of the luminaire layout.

    Implements the host-function protocol of the bridges: :meth:`forward` maps (position [L, 3] m,
    rotation [L, 4] quaternions, dimming [L]) to E [point_count] (float64), and :meth:`vjp` maps a cotangent of E
    back to the three inputs.

    Args:
        scene: The scene (its luminaires' intensity and maintenance factors are kept; layouts change poses
            and dimming only).
        bounces: Diffuse reflections per path (0: direct light only).
        samples: Recorded paths per point for the indirect part.
        seed: Random seed of the recorded paths.
        device: "cpu", "cuda", "cuda:N" or "auto".
        chunks: CPU only: chunks of the points and recorded vertices launched concurrently, each with its own
            gradient arrays (None: one per core; 1: one launch per kernel). CUDA: always one launch.
        visibility_bytes: Most memory [B] for the recorded paths' shadow-ray answers (one byte per recorded vertex
            and luminaire evaluated there: ``PathCache.visibility_slots``), written by the forward evaluation and
            read by the backward pass instead of replaying the BVH queries (``PathCache.evaluate``'s ``seen``);
            above it (or 0) the backward pass replays them, as before (the same values and gradients, slower).
            None: ``MAX_VISIBILITY_BYTES``.
    """

    def __init__(self, scene: Scene, *, bounces: int = DEFAULT_BOUNCES, samples: int = DEFAULT_RECORDED_PATHS,
                 seed: int = 0, device: str = DEFAULT_DEVICE, chunks: int | None = None,
                 visibility_bytes: int | None = None) -> None:
        self.device = resolve_device(device)
        ds = DeviceScene.from_scene(scene, device=self.device, bounces=bounces, requires_grad=True, pose_free=True)
        self.device_scene = ds
        self.offsets = ds.offsets
        self.luminaire_count = ds.luminaires.count
        self._light = LightEvaluator(ds, bounces=bounces, seed=seed, chunks=chunks)
        self._paths = self._light.record_paths(samples)
        n = ds.point_count
        self._rows = self._light.ranges(n)
        self._vertices = self._light.ranges(self._paths.vertex_count if self._paths is not None else 0)
        self._slots, self._seen = 0, None
        if self._paths is not None and ds.features.occlusion:
            slots = self._paths.visibility_slots()
            cap = MAX_VISIBILITY_BYTES if visibility_bytes is None else visibility_bytes
            if 0 < self._paths.vertex_count * slots <= cap:
                self._slots = slots
                self._seen = wp.empty(self._paths.vertex_count * slots, dtype=wp.uint8, device=self.device)
        self._tables = [ds.luminaires, *(_private_table(ds.luminaires) for _ in self._rows[1:])]
        self._e_direct = wp.zeros(n, dtype=wp.vec3, device=self.device, requires_grad=True)
        self._adj_indirect = wp.zeros(n, dtype=float, device=self.device)
        self._e_indirect = [wp.zeros(n, dtype=float, device=self.device) for _ in self._rows]
        for e in self._e_indirect:  # one cotangent for every chunk's own sum: the backward pass only reads it
            e.grad = self._adj_indirect
        self._tapes: list[wp.Tape] = []
        self._pending: tuple[NDArray[np.float64], ...] | None = None
        self._inputs: tuple[NDArray[np.float64], ...] | None = None
        self._E: NDArray[np.float64] | None = None

    @property
    def chunks(self) -> int:
        """Chunks of the points and recorded vertices evaluated concurrently (CPU: one per core; CUDA: 1)."""
        return len(self._rows)

    @property
    def visibility_nbytes(self) -> int:
        """Memory held for the recorded paths' shadow-ray answers [B] (0: they are traced inside the Tape)."""
        return self._seen.shape[0] if self._seen is not None else 0

    @property
    def point_count(self) -> int:
        """Number of measuring points."""
        return self.device_scene.point_count

    @property
    def output_size(self) -> int:
        """Length of :meth:`forward`'s result (the bridges' contract): the number of measuring points."""
        return self.point_count

    def _inputs_of(self, position: ArrayLike, rotation: ArrayLike, dimming: ArrayLike
                   ) -> tuple[NDArray[np.float64], ...]:
        count = self.luminaire_count
        return (np.array(position, dtype=np.float64).reshape(count, 3),
                np.array(rotation, dtype=np.float64).reshape(count, 4),
                np.array(dimming, dtype=np.float64).reshape(count))

    def forward(self, position: ArrayLike, rotation: ArrayLike, dimming: ArrayLike) -> NDArray[np.float64]:
        """Illuminance [lx] at every measuring point (maintained), float64, shape [point_count].

        Args:
            position: World positions [m], shape [L, 3].
            rotation: Quaternions (x, y, z, w), shape [L, 4] (normalised in the kernels).
            dimming: Dimming levels, shape [L].
        """
        return forward_together([self], [(position, rotation, dimming)])[0]

    def vjp(self, inputs: tuple[ArrayLike, ArrayLike, ArrayLike], cotangent: ArrayLike
            ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Cotangent c of E [1/lx] pulled back to the inputs: (Σᵢ cᵢ ∂Eᵢ/∂position [L, 3],
        ∂/∂rotation components [L, 4], ∂/∂dimming [L]), float64.

        Runs :meth:`forward` first unless it was the last call's input (the Tape replays at the current arrays).
        """
        return vjp_together([self], [inputs], [cotangent])[0]

    def _set(self, position: ArrayLike, rotation: ArrayLike, dimming: ArrayLike) -> bool:
        """Write the layout into the device arrays unless it is the last one evaluated; whether it was new."""
        inputs = self._inputs_of(position, rotation, dimming)
        if self._inputs is not None and all(np.array_equal(a, b) for a, b in zip(inputs, self._inputs, strict=True)):
            return False
        self._inputs = None  # until the launches are recorded
        self.device_scene.set_layout(Layout(*inputs))
        for table in self._tables[1:]:
            for name in POSE_FIELDS:
                wp.copy(getattr(table, name), getattr(self.device_scene.luminaires, name))
        for e in self._e_indirect:
            e.zero_()
        self._pending = inputs
        return True

    def _forward_chunk(self, tape: wp.Tape, k: int) -> None:
        """Chunk k: the direct light of its points and the recorded paths' light of its vertices, on its own
        luminaire table (own gradient arrays) into its own indirect sum."""
        self._light.direct(self._e_direct, luminaires=self._tables[k], rows=self._rows[k])
        if self._paths is not None:
            v0, v1 = self._vertices[k]
            if self._seen is None:
                self._paths.evaluate(self._e_indirect[k], self._tables[k], vertices=(v0, v1))
            else:
                self._paths.evaluate(self._e_indirect[k], self._tables[k], vertices=(v0, v1), tape=tape,
                                     seen=self._seen[v0 * self._slots:v1 * self._slots])

    def _collect(self, tapes: list[wp.Tape]) -> None:
        """Keep the chunks' tapes and add up E after the launches of :meth:`_set`'s layout."""
        self._tapes, self._inputs = tapes, self._pending
        indirect = np.sum([e.numpy() for e in self._e_indirect], axis=0, dtype=np.float64)
        self._E = self.device_scene.to_lux(self._e_direct) + indirect

    def _seed_adjoint(self, cotangent: ArrayLike) -> bool:
        """Zero the gradient arrays and write the cotangent of E [1/lx]; whether there is a backward pass to run."""
        c = np.asarray(cotangent, dtype=np.float64).reshape(self.point_count)
        for table in self._tables:
            for name in POSE_FIELDS:
                getattr(table, name).grad.zero_()
        if not np.any(c != 0):
            return False
        self._e_direct.grad.assign((c[:, None] * self.device_scene.lux_weights[None, :]).astype(np.float32))
        self._adj_indirect.assign(c.astype(np.float32))
        return True

    def _gradients(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The chunks' gradient arrays added up: by position, rotation and dimming."""
        position, rotation, scale = (np.sum([getattr(t, name).grad.numpy() for t in self._tables], axis=0,
                                            dtype=np.float64) for name in POSE_FIELDS)
        return position, rotation, scale * self.device_scene.scale_per_dimming


def forward_together(models: list[IlluminanceModel], inputs: list[tuple[ArrayLike, ArrayLike, ArrayLike]]
                     ) -> list[NDArray[np.float64]]:
    """Each model's E [lx] (float64, [point_count]) at its (position, rotation, dimming), the models evaluated
    together: every chunk of every model in one batch of launches (CPU: the pool's threads take them all; CUDA:
    queued back to back before one synchronisation). Distinct models on one device; a model whose input is its last
    one's returns that result without a launch."""
    fresh = [m for m, x in zip(models, inputs, strict=True) if m._set(*x)]
    if fresh:
        tape = wp.Tape()
        with tape:  # the chunks' launches, recorded from the pool's threads
            fresh[0]._light.in_parallel([functools.partial(m._forward_chunk, tape, k) for m in fresh
                                         for k in range(m.chunks)])
        tapes = _split_tape(tape, [t for m in fresh for t in m._tables])
        for m in fresh:
            m._collect(tapes[:m.chunks])
            tapes = tapes[m.chunks:]
    return [m._E.copy() for m in models]


def vjp_together(models: list[IlluminanceModel], inputs: list[tuple[ArrayLike, ArrayLike, ArrayLike]],
                 cotangents: list[ArrayLike]) -> list[tuple[NDArray[np.float64], ...]]:
    """Each model's :meth:`IlluminanceModel.vjp` at its inputs and cotangent of E, the backward passes of every
    chunk of every model run together (as :func:`forward_together`)."""
    forward_together(models, inputs)
    tapes = [tape for m, c in zip(models, cotangents, strict=True) if m._seed_adjoint(c) for tape in m._tapes]
    if tapes:
        models[0]._light.in_parallel([tape.backward for tape in tapes])
    return [m._gradients() for m in models]


POSE_FIELDS = ("pos", "rot", "scale")
"""The luminaire table's differentiated arrays (the layout's position, rotation and dimming)."""


def _private_table(table: LuminaireTable) -> LuminaireTable:
    """A copy of ``table`` that shares every array but the pose fields, which are its own (with gradients): a
    chunk's adjoint buffers, so that concurrent backward launches never add into the same array."""
    copy = LuminaireTable()
    for name in LuminaireTable.vars:
        value = getattr(table, name)
        setattr(copy, name, wp.empty_like(value, requires_grad=True) if name in POSE_FIELDS else value)
    return copy


def _split_tape(tape: wp.Tape, tables: list[LuminaireTable]) -> list[wp.Tape]:
    """The launches of ``tape`` as one tape per chunk: those that read chunk k's luminaire table (in recorded order),
    so that each chunk's backward pass runs on its own thread into its own gradient arrays."""
    tapes = [wp.Tape() for _ in tables]
    for launch in tape.launches:
        inputs = launch[3]  # a recorded launch is [kernel, dim, max_blocks, inputs, outputs, device, ...]
        k = next(k for k, table in enumerate(tables) if any(a is table for a in inputs))
        tapes[k].launches.append(launch)
    return tapes
