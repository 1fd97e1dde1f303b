"""The optimisation problem θ ↦ residuals r(θ): the layout map, the illuminance model and the objective composed,
with the vector-Jacobian product that every solver (optimistix through JAX, torch optimisers) pulls back through.

Reverse mode, step by step: r = objective(E(layout(θ)), layout(θ)) gives
c ↦ (∂r/∂E)ᵀc [per point] and the layout's direct share (spacing, energy) on the host, (∂E/∂layout)ᵀ(·) by one
Warp Tape backward pass (``warp_grad``), and (∂layout/∂θ)ᵀ(·) on the host (``params``).

With a glare constraint (``optimize.glare_term.GlareTerm``), one more residual follows the objective's:
r = w · max(0, g + margin·L) / L, g = smax_k(UGR_k + 2σ_k − UGR_L,k) [UGR] its smooth worst excess over the limits
and L the smallest limit: the relative excess over the limit lowered by the margin, as the objective's terms.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kido_warp.optimize.objective import Objective
from kido_warp.optimize.params import Layout, LayoutSpace
from kido_warp.optimize.warp_grad import IlluminanceModel, forward_together
from kido_warp.optimize.warp_grad import vjp_together as warp_vjp_together


class GlareConstraint(Protocol):
    """What the problem needs of a glare term (``optimize.glare_term.GlareTerm``)."""

    limits: NDArray[np.float64]
    """UGR_L per observer (∞: none)."""

    def constraint(self, layout: Layout) -> tuple[float, tuple[NDArray[np.float64], ...]]:
        """g [UGR] (≤ 0: every observer passes) and dg/d(position [L, 3], rotation [L, 4], dimming [L])."""


CACHE_SIZE = 8
"""Recent θ whose illuminance is kept (line searches and progress reports revisit points)."""


class LayoutProblem:
    """r(θ) [K] and its VJP; also the host-function protocol of the bridges (``forward``, ``vjp``, ``output_size``).

    Args:
        space: θ ↦ layout.
        model: layout ↦ illuminance E [lx] per point (its scene's surfaces must be the objective's).
        objective: (E, layout) ↦ residuals.

    Attributes:
        evaluations: Number of illuminance evaluations (forward passes) so far.
        backward_passes: Number of Warp backward passes so far.
    """

    def __init__(self, space: LayoutSpace, model: IlluminanceModel, objective: Objective,
                 glare: GlareConstraint | None = None, glare_weight: float = 1.0) -> None:
        self.space = space
        self.model = model
        self.objective = objective
        self.glare = glare
        self.glare_weight = float(glare_weight)
        self.glare_limit = float(np.min(glare.limits[np.isfinite(glare.limits)])) if glare is not None else 0.0
        self.evaluations = 0
        self.backward_passes = 0
        self._cache: OrderedDict[bytes, tuple[Layout, NDArray[np.float64], NDArray[np.float64]]] = OrderedDict()
        self._glare_grads: dict[bytes, tuple[NDArray[np.float64], ...]] = {}

    @property
    def size(self) -> int:
        """Length of θ."""
        return self.space.size

    @property
    def output_size(self) -> int:
        """Number of residuals K (the objective's, then the glare constraint's, if any)."""
        return self.objective.size + (self.glare is not None)

    def evaluate(self, theta: ArrayLike) -> tuple[Layout, NDArray[np.float64], NDArray[np.float64]]:
        """(layout, E [lx] per point, residuals r) at θ (cached)."""
        theta = np.asarray(theta, dtype=np.float64).reshape(self.size)
        key = theta.tobytes()
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        layout = self.space.layout(theta)
        E, r, grads = self._residuals(layout)
        self.evaluations += 1
        self._cache[key] = (layout, E, r)
        self._glare_grads[key] = grads
        if len(self._cache) > CACHE_SIZE:
            self._glare_grads.pop(self._cache.popitem(last=False)[0], None)
        return layout, E, r

    def evaluate_layout(self, layout: Layout) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(E [lx] per point, residuals r) of any layout of the space's luminaires (e.g. one off the θ map, such
        as a trimmed or projected one)."""
        return self._residuals(layout)[:2]

    def _residuals(self, layout: Layout) -> tuple[NDArray[np.float64], NDArray[np.float64], tuple]:
        """E, r and the glare residual's gradient by (position, rotation, dimming) (empty without glare)."""
        E = self.model.forward(layout.position, layout.rotation, layout.dimming)
        r = self.objective.residuals(E, layout.position, layout.dimming)
        if self.glare is None:
            return E, r, ()
        g, grads = self.glare.constraint(layout)
        excess = g + self.objective.margin * self.glare_limit
        scale = self.glare_weight / self.glare_limit
        if np.isnan(excess):  # never let a NaN pass as a met limit
            return E, np.append(r, np.nan), ()
        if excess <= 0:
            return E, np.append(r, 0.0), ()
        return E, np.append(r, scale * excess), tuple(scale * np.asarray(a, dtype=np.float64) for a in grads)

    def forward(self, theta: ArrayLike) -> NDArray[np.float64]:
        """Residuals r(θ), float64 [K] (NaN where the illuminance was not finite)."""
        return self.evaluate(theta)[2].copy()

    def loss(self, theta: ArrayLike) -> float:
        """J(θ) = ½ Σ rₖ²."""
        r = self.evaluate(theta)[2]
        return 0.5 * float(r @ r)

    def vjp(self, inputs: tuple[ArrayLike], cotangent: ArrayLike) -> tuple[NDArray[np.float64]]:
        """(Σₖ cₖ ∂rₖ/∂θ,) for a cotangent c [K] at θ = inputs[0]."""
        return (vjp_together([self], [inputs[0]], [cotangent])[0],)

    def _host_adjoint(self, theta: ArrayLike, cotangent: ArrayLike
                      ) -> tuple[Layout, NDArray[np.float64], list[NDArray[np.float64]]]:
        """The parts of the VJP on the host: (layout, cotangent of E [per point], the layout's direct share
        [∂/∂position, ∂/∂rotation, ∂/∂dimming] from the objective and the glare residual)."""
        layout, E, _ = self.evaluate(theta)
        c = np.asarray(cotangent, dtype=np.float64).reshape(self.output_size)
        k = self.objective.size
        adj_E, adj_position, adj_dimming = self.objective.vjp(E, layout.position, layout.dimming, c[:k])
        direct = [adj_position, np.zeros_like(layout.rotation), adj_dimming]
        glare_grads = self._glare_grads.get(np.asarray(theta, dtype=np.float64).reshape(self.size).tobytes(), ())
        if glare_grads and c[k] != 0:
            direct = [a + c[k] * g for a, g in zip(direct, glare_grads, strict=True)]
        return layout, adj_E, direct

    def value_and_grad(self, theta: ArrayLike) -> tuple[float, NDArray[np.float64]]:
        """J(θ) and dJ/dθ = (∂r/∂θ)ᵀ r."""
        r = self.evaluate(theta)[2]
        return 0.5 * float(r @ r), self.vjp((theta,), r)[0]


def evaluate_together(problems: list[LayoutProblem], thetas: list[ArrayLike]) -> list[NDArray[np.float64]]:
    """Each problem's residuals r(θ) [K] at its θ, the illuminance of every problem not cached at its θ evaluated
    together (``warp_grad.forward_together``: one batch of launches). Distinct problems (each its own model)."""
    misses = [(p, p.space.layout(np.asarray(t, dtype=np.float64).reshape(p.size))) for p, t in
              zip(problems, thetas, strict=True) if np.asarray(t, dtype=np.float64).tobytes() not in p._cache]
    if misses:
        forward_together([p.model for p, _ in misses], [(x.position, x.rotation, x.dimming) for _, x in misses])
    return [p.forward(t) for p, t in zip(problems, thetas, strict=True)]


def vjp_together(problems: list[LayoutProblem], thetas: list[ArrayLike], cotangents: list[ArrayLike]
                 ) -> list[NDArray[np.float64]]:
    """Each problem's Σₖ cₖ ∂rₖ/∂θ [n] at its θ and cotangent c [K], the Warp backward passes of every problem run
    together (``warp_grad.vjp_together``)."""
    evaluate_together(problems, thetas)
    parts = [p._host_adjoint(t, c) for p, t, c in zip(problems, thetas, cotangents, strict=True)]
    lit = [k for k, (_, adj_E, _) in enumerate(parts) if np.any(adj_E != 0)]
    grads = warp_vjp_together([problems[k].model for k in lit],
                              [(parts[k][0].position, parts[k][0].rotation, parts[k][0].dimming) for k in lit],
                              [parts[k][1] for k in lit])
    out = []
    for k, (p, t, (_, _, direct)) in enumerate(zip(problems, thetas, parts, strict=True)):
        if k in lit:
            p.backward_passes += 1
            direct = [a + g for a, g in zip(direct, grads[lit.index(k)], strict=True)]
        out.append(p.space.pullback(t, *direct))
    return out


class StackedProblems:
    """Several problems of the same residual size as one host function of stacked θ [S, n] → r [S, K] (the JAX
    bridge's batched form, ``jax_function(..., batched=True)``): one call evaluates every problem together.

    Attributes:
        live: Which problems to evaluate (the others get zero residuals and gradients: a finished start whose
            result the caller keeps).
    """

    def __init__(self, problems: list[LayoutProblem]) -> None:
        self.problems = problems
        self.live = np.ones(len(problems), dtype=bool)

    @property
    def output_size(self) -> int:
        """K, every problem's number of residuals."""
        return self.problems[0].output_size

    def _rows(self, theta: ArrayLike) -> NDArray[np.float64]:
        return np.broadcast_to(np.asarray(theta, dtype=np.float64), (len(self.problems), self.problems[0].size))

    def forward(self, theta: ArrayLike) -> NDArray[np.float64]:
        """r [S, K] at θ [S, n] (zeros for problems not ``live``)."""
        rows, out = self._rows(theta), np.zeros((len(self.problems), self.output_size))
        live = np.flatnonzero(self.live)
        out[live] = evaluate_together([self.problems[k] for k in live], [rows[k] for k in live])
        return out

    def vjp(self, inputs: tuple[ArrayLike], cotangent: ArrayLike) -> tuple[NDArray[np.float64]]:
        """(Σₖ cₖ ∂rₖ/∂θ [S, n],) for cotangents c [S, K] at θ [S, n] = inputs[0] (zeros where not ``live``)."""
        rows = self._rows(inputs[0])
        c = np.broadcast_to(np.asarray(cotangent, dtype=np.float64), (len(self.problems), self.output_size))
        out, live = np.zeros_like(rows), np.flatnonzero(self.live)
        out[live] = vjp_together([self.problems[k] for k in live], [rows[k] for k in live], [c[k] for k in live])
        return (out,)
