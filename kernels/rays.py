"""Ray queries against the scene geometry, alpha cut-outs included: the one intersection code of every kernel.

* ``ray_eps(geo, p) -> float``: the robust ray offset at ``p`` [m].
* ``make_closest_hit(features)(geo, origin, w, t_max) -> (hit, t, face, normal)``: the nearest solid triangle.
* ``make_occluded(features)(geo, p, n, target, eps) -> bool``: whether solid geometry blocks the segment.

Without ``features.cutouts`` these are Warp's own queries (``mesh_query_ray``, ``mesh_query_ray_anyhit``), so
scenes without cut-outs compile exactly the code they always did. With it, a hit on a cut-out triangle
(``SceneGeometry.cut_row`` ≥ 0) looks up its texel: the barycentric (u, v) of the hit weight the corners' uv
(Warp's convention: p = u·p0 + v·p1 + (1 − u − v)·p2), the texel is the nearest one under the material's wrap
modes, and an open texel (alpha below the cutoff) lets the ray go on from just past it, up to
``MAX_CUTOUT_PASSES`` times (then the next cut-out surface counts as solid: a bounded loop, conservative).
Occlusion then needs the nearest hit rather than any hit: only scenes with cut-outs pay for it.
"""

import warp as wp

from kido_warp.kernels.factory import kernel_factory
from kido_warp.types import WRAP_CLAMP, WRAP_MIRROR, Features, SceneGeometry

MAX_CUTOUT_PASSES = wp.constant(32)
"""Open texels a ray may pass before the next cut-out surface stops it."""


@wp.func
def ray_eps(geo: SceneGeometry, p: wp.vec3) -> float:
    """Ray-origin offset at ``p`` [m]: ``eps_rel`` × max(1 m, |p|∞), so precision holds at any coordinate scale."""
    return geo.eps_rel * wp.max(1.0, wp.max(wp.abs(p[0]), wp.max(wp.abs(p[1]), wp.abs(p[2]))))


@wp.func
def occluded(geo: SceneGeometry, p: wp.vec3, n: wp.vec3, target: wp.vec3, eps: float) -> bool:
    """Whether a triangle blocks the segment from ``p`` to ``target`` (no cut-outs).

    ``mesh_query_ray_anyhit`` has no t_min, so the ray starts ``eps`` off the surface along ``n`` (the side
    facing ``target``: a point never shadows itself) and stops ``eps`` short of the target. Any-hit tests the
    same triangles as ``mesh_query_ray`` (same yes/no answer) but stops at the first blocker.
    """
    o = p + n * eps
    to = target - o
    dist = wp.length(to)
    blocked = bool(False)
    if dist > 2.0 * eps:
        blocked = wp.mesh_query_ray_anyhit(geo.mesh, o, to / dist, dist - eps)
    return blocked


@wp.func_grad(occluded)
def adj_occluded(geo: SceneGeometry, p: wp.vec3, n: wp.vec3, target: wp.vec3, eps: float, adj_blocked: bool):
    """Visibility is a 0/1 factor with no gradient (docs/design.md, Warp: visibility): skip the adjoint of the BVH
    query, which would only propagate zeros at the price of a second BVH traversal (about half of a Tape's
    backward pass through the path-vertex evaluation)."""
    pass


@wp.func
def wrapped_texel(x: float, size: int, mode: int) -> int:
    """Index of the texel under texture coordinate ``x`` on an axis of ``size`` texels (glTF wrap ``mode``)."""
    i = int(wp.floor(x * float(size)))
    if mode == WRAP_CLAMP:
        return wp.clamp(i, 0, size - 1)
    if mode == WRAP_MIRROR:
        period = i % (2 * size)
        if period < 0:
            period += 2 * size
        if period >= size:
            period = 2 * size - 1 - period
        return period
    repeat = i % size
    if repeat < 0:
        repeat += size
    return repeat


@wp.func
def cut_open(geo: SceneGeometry, face: int, u: float, v: float) -> bool:
    """Whether the point at barycentric (u, v) of triangle ``face`` lies on an open texel of a cut-out."""
    row = geo.cut_row[face]
    if row < 0:
        return False
    uv = geo.cut_uv[3 * row] * u + geo.cut_uv[3 * row + 1] * v + geo.cut_uv[3 * row + 2] * (1.0 - u - v)
    m = geo.cut_mask[row]
    size = geo.mask_size[m]
    wrap = geo.mask_wrap[m]
    x = wrapped_texel(uv[0], size[0], wrap[0])
    y = wrapped_texel(uv[1], size[1], wrap[1])
    return geo.mask_texels[geo.mask_offset[m] + y * size[0] + x] == wp.uint8(0)


@wp.func
def closest_solid_hit(geo: SceneGeometry, origin: wp.vec3, w: wp.vec3, t_max: float):
    """(hit, t, face, normal) of the nearest triangle along the unit ``w`` within ``t_max`` that is solid where
    the ray meets it; open texels of cut-outs are passed (at most MAX_CUTOUT_PASSES of them)."""
    travelled = float(0.0)
    for _pass in range(MAX_CUTOUT_PASSES + 1):
        q = wp.mesh_query_ray(geo.mesh, origin + w * travelled, w, t_max - travelled)
        if not q.result:
            return False, float(0.0), int(-1), wp.vec3(0.0)
        t = travelled + q.t
        if _pass == MAX_CUTOUT_PASSES or not cut_open(geo, q.face, q.u, q.v):
            return True, t, q.face, q.normal
        travelled = t + ray_eps(geo, origin + w * t)
        if travelled >= t_max:
            return False, float(0.0), int(-1), wp.vec3(0.0)
    return False, float(0.0), int(-1), wp.vec3(0.0)


@wp.func
def closest_hit(geo: SceneGeometry, origin: wp.vec3, w: wp.vec3, t_max: float):
    """(hit, t, face, normal) of the nearest triangle along the unit ``w`` within ``t_max`` (no cut-outs)."""
    q = wp.mesh_query_ray(geo.mesh, origin, w, t_max)
    return q.result, q.t, q.face, q.normal


@wp.func
def occluded_by_solid(geo: SceneGeometry, p: wp.vec3, n: wp.vec3, target: wp.vec3, eps: float) -> bool:
    """``occluded`` where the rays pass the open texels of cut-outs."""
    o = p + n * eps
    to = target - o
    dist = wp.length(to)
    blocked = bool(False)
    if dist > 2.0 * eps:
        hit, _t, _face, _normal = closest_solid_hit(geo, o, to / dist, dist - eps)
        blocked = hit
    return blocked


@wp.func_grad(occluded_by_solid)
def adj_occluded_by_solid(geo: SceneGeometry, p: wp.vec3, n: wp.vec3, target: wp.vec3, eps: float,
                          adj_blocked: bool):
    """No gradient through visibility, as ``adj_occluded``."""
    pass


@kernel_factory
def make_closest_hit(features: Features) -> wp.Function:
    """The closest-hit func of a scene: ``closest_solid_hit`` with cut-outs, else Warp's plain query."""
    return closest_solid_hit if features.cutouts else closest_hit


@kernel_factory
def make_occluded(features: Features) -> wp.Function:
    """The occlusion func of a scene: ``occluded_by_solid`` with cut-outs, else ``occluded``."""
    return occluded_by_solid if features.cutouts else occluded
