"""JAX functions over the Warp gradient: ``jax.pure_callback`` forward and backward tied by ``jax.custom_vjp``.

Any ``warp_grad.HostFunction`` (``forward(*arrays) -> array [output_size]``, ``vjp(inputs, cotangent)``;
``IlluminanceModel``, ``LayoutProblem``) becomes a JAX function, differentiable in reverse
mode, jittable, usable by optimistix. Traps avoided (docs/design.md, Warp: JAX): no Warp FFI, so no uint64 mesh id in
XLA; ``vmap_method="sequential"`` (a batch runs one call per member: the only exact choice for kernels that
loop over luminaires, and what Jacobians by ``vmap`` of the VJP use); float32 on the JAX side (no x64 mix),
float64 on the host. There is no forward mode: least-squares solvers need ``options={"jac": "bwd"}``.

JAX is imported inside the functions: it is an optional dependency.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from kido_warp.optimize.warp_grad import HostFunction


def jax_function(host: HostFunction, *, batched: bool = False) -> Callable[..., Any]:
    """``host`` as a JAX function of float32 arrays with a custom VJP (one Warp backward pass per cotangent).

    ``batched``: under ``jax.vmap`` the host is called once with the whole batch (``vmap_method="expand_dims"``: a
    leading batch axis on every input, size 1 where unbatched; ``problem.StackedProblems``) instead of once per
    member; ``host.output_size`` is then one member's.

    Example::

        residuals = jax_function(problem)                  # θ [n] -> r [K]
        loss = lambda theta: 0.5 * jnp.sum(residuals(theta) ** 2)
        jax.value_and_grad(loss)(theta0)
    """
    import jax
    import jax.numpy as jnp

    out_struct = jax.ShapeDtypeStruct((host.output_size,), jnp.float32)
    vmap_method = "expand_dims" if batched else "sequential"

    def forward_host(*inputs: np.ndarray) -> np.ndarray:
        return np.asarray(host.forward(*(np.asarray(x, dtype=np.float64) for x in inputs)), dtype=np.float32)

    def vjp_host(*arrays: np.ndarray) -> tuple[np.ndarray, ...]:
        *inputs, cotangent = (np.asarray(a, dtype=np.float64) for a in arrays)
        grads = host.vjp(tuple(inputs), cotangent)
        return tuple(np.asarray(g, dtype=np.float32).reshape(x.shape) for g, x in zip(grads, inputs, strict=True))

    @jax.custom_vjp
    def function(*inputs):
        return jax.pure_callback(forward_host, out_struct, *inputs, vmap_method=vmap_method)

    def function_fwd(*inputs):
        return function(*inputs), inputs

    def function_bwd(inputs, cotangent):
        structs = tuple(jax.ShapeDtypeStruct(jnp.shape(x), jnp.float32) for x in inputs)
        return jax.pure_callback(vjp_host, structs, *inputs, cotangent, vmap_method=vmap_method)

    function.defvjp(function_fwd, function_bwd)
    return function
