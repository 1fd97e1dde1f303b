"""Direct light from luminaires at a point: candela lookup in the luminaire frame, 1/r², cosine, shadow ray.

Everything here is a ``@wp.func`` (or a cached factory returning one, specialised on ``Features``) and stays
differentiable w.r.t. luminaire position, rotation and scale: lengths come in as ints (never ``arr.shape``
inside a func, docs/design.md, Warp: shapes in funcs), the table search is an unrolled loop (dynamic loops are
not replayed in the backward pass, docs/design.md, Warp: dynamic loops) and the sum over luminaires only
accumulates additively. Visibility is a 0/1 factor (Warp does not differentiate it: no shadow-edge term).

Public device API (used by the direct kernel and by the path tracer's next-event estimation):
    * ``make_luminaire_irradiance(features, area=False)(geo, lum, l, p, n) -> wp.vec3``: irradiance from
      luminaire ``l`` (``area=True``: near-field area sampling of luminous openings, for measuring points;
      ``visibility="record"`` / ``"read"``: the point model with the shadow ray's answer returned / given).
    * ``make_luminaires_irradiance(features, area=False)(geo, lum, first, stop, p, n) -> wp.vec3``: summed over
      the luminaires ``first … stop − 1``.
    * ``ray_eps`` and ``occluded`` come from :mod:`kido_warp.kernels.rays` (the ray queries, cut-outs included).
The normal ``n`` is one-sided: only light arriving from the side it points to counts. A measuring point
passes its own normal; a path vertex on (two-sided) geometry passes the normal flipped toward the incoming
ray. The result follows the channel convention of ``kido_warp.types``.
"""

import warp as wp

from kido_warp.kernels.factory import kernel_factory
from kido_warp.kernels.rays import make_occluded, ray_eps
from kido_warp.types import (
    LUMINAIRE_DIRECTIONAL,
    LUMINAIRE_PHOTOMETRIC,
    LUMINAIRE_POINT,
    LUMINAIRE_SPOT,
    OPENING_ROUND,
    R2_MIN_M2,
    TABLE_SEARCH_STEPS,
    Features,
    LuminaireTable,
    SceneGeometry,
)

VISIBILITY_MODES = ("trace", "record", "read")
"""Shadow rays at path vertices: traced, traced and their answers recorded into a visibility array (forward
only), or read from it instead of traced (``trace.make_vertex_irradiance``)."""
KHR_MIN_CONE_DELTA = wp.constant(1.0e-3)
"""Smallest cos(inner) − cos(outer) of a spot (KHR_lights_punctual's reference implementation)."""
GOLDEN_CONJUGATE = wp.constant(0.6180339887498949)
"""(√5 − 1)/2: the Fibonacci-lattice / sunflower-spiral increment."""
R2_ALPHA2 = wp.constant(0.5698402909980532)
"""1/ρ² with ρ the plastic number: the second increment of the R2 sequence (Roberts 2018)."""


@wp.func
def table_cell(angles: wp.array[float], offset: int, count: int, x: float) -> int:
    """Largest i in [0, count − 2] with angles[offset + i] ≤ x (0 if none): ``searchsorted(right) − 1``, clipped.

    An unrolled binary search over at most 2**TABLE_SEARCH_STEPS + 1 ascending angles.
    """
    lo = int(0)
    hi = count - 1
    for _step in range(wp.static(TABLE_SEARCH_STEPS)):
        if hi - lo > 1:
            mid = (lo + hi) // 2
            if angles[offset + mid] <= x:
                lo = mid
            else:
                hi = mid
    return lo


@wp.func
def table_fraction(angles: wp.array[float], i0: int, i1: int, x: float) -> float:
    """Position of x between angles[i0] and angles[i1] in [0, 1] (0 for a single-angle table)."""
    t = float(0.0)
    if i1 > i0:
        t = wp.clamp((x - angles[i0]) / (angles[i1] - angles[i0]), 0.0, 1.0)
    return t


@wp.func
def table_intensity(lum: LuminaireTable, l: int, gamma_deg: float, c_deg: float) -> float:
    """Tabulated intensity [cd] of luminaire ``l`` at (γ, C) [deg], bilinear, 0 outside the γ range.

    Exactly ``Photometry.intensity_at``; ``c_deg`` must already be wrapped into [0, 360].
    """
    go = lum.gamma_offset[l]
    ng = lum.gamma_count[l]
    co = lum.c_offset[l]
    nc = lum.c_count[l]
    ig = table_cell(lum.gamma_deg, go, ng, gamma_deg)
    ig1 = wp.min(ig + 1, ng - 1)
    tg = table_fraction(lum.gamma_deg, go + ig, go + ig1, gamma_deg)
    ic = table_cell(lum.c_deg, co, nc, c_deg)
    tc = table_fraction(lum.c_deg, co + ic, co + ic + 1, c_deg)
    row0 = lum.candela_offset[l] + ic * ng
    row1 = row0 + ng
    cd = lum.candela
    lo = cd[row0 + ig] * (1.0 - tg) + cd[row0 + ig1] * tg
    hi = cd[row1 + ig] * (1.0 - tg) + cd[row1 + ig1] * tg
    inside = gamma_deg >= lum.gamma_deg[go] and gamma_deg <= lum.gamma_deg[go + ng - 1]
    value = float(0.0)
    if inside:
        value = lo * (1.0 - tc) + hi * tc
    return value


@wp.func
def local_angles(q: wp.quat, w: wp.vec3) -> wp.vec2:
    """(γ, C) [deg] of the world direction ``w`` in the luminaire frame ``q``; C wrapped into [0, 360).

    atan2 for both angles: acos loses γ near the axis in float32 (docs/design.md, Warp: C0 table).
    """
    wl = wp.quat_rotate_inv(q, w)
    gamma = wp.degrees(wp.atan2(wp.length(wp.vec2(wl[0], wl[1])), -wl[2]))
    c = wp.degrees(wp.atan2(wl[1], wl[0]))
    if c < 0.0:
        c = c + 360.0
    return wp.vec2(gamma, c)


@wp.func
def spot_falloff(cos_theta: float, cos_inner: float, cos_outer: float) -> float:
    """KHR_lights_punctual smooth cone attenuation: t = clamp((cos θ − cos_o)/(cos_i − cos_o), 0, 1); t²."""
    t = wp.clamp((cos_theta - cos_outer) / wp.max(KHR_MIN_CONE_DELTA, cos_inner - cos_outer), 0.0, 1.0)
    return t * t


@wp.func
def fract(x: float) -> float:
    """x − floor(x), in [0, 1)."""
    return x - wp.floor(x)


@wp.func
def opening_point(size: wp.vec3, shape: int, k: int, count: int) -> wp.vec3:
    """Emission point ``k`` of ``count`` on an opening centred on the luminaire (luminaire frame) [m].

    A deterministic low-discrepancy lattice, the same for every call: a Fibonacci lattice over a box
    (x, y), a sunflower (Vogel) spiral over an ellipse, and the R2 sequence's second component for the height.
    """
    u = (float(k) + 0.5) / float(count)
    v = fract(float(k) * GOLDEN_CONJUGATE)
    w = fract(0.5 + float(k) * R2_ALPHA2) - 0.5
    x = (u - 0.5) * size[0]
    y = (v - 0.5) * size[1]
    if shape == OPENING_ROUND:
        r = wp.sqrt(u)
        phi = 2.0 * wp.pi * v
        x = 0.5 * size[0] * r * wp.cos(phi)
        y = 0.5 * size[1] * r * wp.sin(phi)
    return wp.vec3(x, y, w * size[2])


@kernel_factory
def make_luminaire_irradiance(features: Features, *, area: bool = False, visibility: str = "trace") -> wp.Function:
    """Irradiance func ``(geo, lum, l, p, n) -> wp.vec3`` from luminaire ``l``, specialised on ``features``.

    Point model: E = I(ω) · scale · weights · max(cos θ, 0) / max(r², R2_MIN_M2) · visibility, with ω the
    direction from the luminaire to ``p`` in its frame; directional: E = scale · weights · max(cos θ, 0) ·
    visibility with no 1/r². Code for luminaire kinds the scene lacks and shadow rays when nothing can
    occlude are compiled out.

    With ``area`` (and ``features.has_area``), a tabulated luminaire with a luminous opening is an area source
    for points closer than ``lum.near_dist``: ``lum.area_samples`` emission points over the opening, each
    radiating the luminaire's distribution divided by their number, each with its own shadow ray (the far
    field keeps the point model). Measuring points use it; next-event estimation at path vertices should
    keep the default point model (AREA_SAMPLES times fewer shadow rays; the references treat luminaires as
    points).

    ``visibility`` (point model only) separates the shadow ray from the light, for the differentiable evaluation
    of recorded paths, whose Tape would otherwise replay every BVH query in its backward pass: ``"record"`` gives
    ``(geo, lum, l, p, n) -> (wp.vec3, bool)``, the irradiance and whether the light reaches (p, n) (False only
    where a shadow ray is cast and blocked; forward only), and ``"read"`` gives
    ``(geo, lum, l, p, n, seen) -> wp.vec3``, the irradiance with that answer given instead of traced (bitwise
    the same value at the pose it was recorded at).
    """
    if visibility not in VISIBILITY_MODES or (visibility != "trace" and area):
        raise ValueError(f"visibility {visibility!r} (area {area}): 'trace', or 'record'/'read' for the point model")
    area_sampling = area and features.has_area
    blocked = make_occluded(features)

    @wp.func
    def source_value(lum: LuminaireTable, l: int, kind: int, q: wp.quat, src: wp.vec3, p: wp.vec3,
                     n: wp.vec3) -> float:
        """I(ω) · max(cos θ, 0) / r² [cd/m² per unit scale] from a source point ``src`` (no visibility)."""
        d = src - p
        r2 = wp.max(wp.dot(d, d), R2_MIN_M2)
        wi = d / wp.sqrt(r2)  # toward the source; shorter than 1 only inside the r² floor
        intensity = float(0.0)
        if wp.static(features.has_point):
            if kind == LUMINAIRE_POINT:
                intensity = 1.0
        if wp.static(features.has_spot):
            if kind == LUMINAIRE_SPOT:
                wl = wp.quat_rotate_inv(q, -wi)
                intensity = spot_falloff(-wl[2] / wp.max(wp.length(wl), 1.0e-30), lum.cos_inner[l], lum.cos_outer[l])
        if wp.static(features.has_photometric):
            if kind == LUMINAIRE_PHOTOMETRIC:
                angles = local_angles(q, -wi)
                intensity = table_intensity(lum, l, angles[0], angles[1])
        return intensity * wp.max(wp.dot(n, wi), 0.0) / r2

    @wp.func
    def visible_value(geo: SceneGeometry, value: float, p: wp.vec3, n: wp.vec3, target: wp.vec3,
                      eps: float) -> float:
        """``value``, or 0 when geometry blocks the way to ``target`` (no ray when value is 0 or nothing occludes)."""
        result = value
        if wp.static(features.occlusion):
            if value > 0.0:
                if blocked(geo, p, n, target, eps):
                    result = 0.0
        return result

    @wp.func
    def opening_value(geo: SceneGeometry, lum: LuminaireTable, l: int, kind: int, q: wp.quat, p: wp.vec3,
                      n: wp.vec3, eps: float) -> float:
        """Mean of ``source_value`` × visibility over the opening's emission points (additive: differentiable)."""
        count = lum.area_samples
        size = lum.opening[l]
        shape = lum.opening_shape[l]
        total = float(0.0)
        for k in range(count):
            src = lum.pos[l] + wp.quat_rotate(q, opening_point(size, shape, k, count))
            total += visible_value(geo, source_value(lum, l, kind, q, src, p, n), p, n, src, eps)
        return total / float(count)

    @wp.func
    def point_source(geo: SceneGeometry, lum: LuminaireTable, l: int, kind: int, q: wp.quat, p: wp.vec3,
                     n: wp.vec3):
        """Point model of luminaire ``l`` at (p, n): (I · cos θ / r² per unit scale, or cos θ for a directional
        light; no visibility) and the target of its shadow ray."""
        value = float(0.0)
        target = lum.pos[l]
        if wp.static(features.has_directional):
            if kind == LUMINAIRE_DIRECTIONAL:
                wi = wp.quat_rotate(q, wp.vec3(0.0, 0.0, 1.0))  # toward the light: opposite its travel
                value = wp.max(wp.dot(n, wi), 0.0)
                target = p + wi * geo.ray_max
        if kind != LUMINAIRE_DIRECTIONAL:
            value = source_value(lum, l, kind, q, lum.pos[l], p, n)
        return value, target

    @wp.func
    def luminaire_irradiance(geo: SceneGeometry, lum: LuminaireTable, l: int, p: wp.vec3, n: wp.vec3) -> wp.vec3:
        kind = lum.kind[l]
        q = wp.normalize(lum.rot[l])
        eps = float(0.0)
        if wp.static(features.occlusion):
            eps = ray_eps(geo, p)
        value = float(0.0)
        near = bool(False)
        if wp.static(area_sampling):
            if kind != LUMINAIRE_DIRECTIONAL:
                d = lum.pos[l] - p
                near = wp.dot(d, d) < lum.near_dist[l] * lum.near_dist[l]
                if near:
                    value = opening_value(geo, lum, l, kind, q, p, n, eps)
        if not near:
            unshadowed, target = point_source(geo, lum, l, kind, q, p, n)
            value = visible_value(geo, unshadowed, p, n, target, eps)
        return lum.weights[l] * (lum.scale[l] * value)

    @wp.func
    def luminaire_irradiance_recorded(geo: SceneGeometry, lum: LuminaireTable, l: int, p: wp.vec3, n: wp.vec3):
        """(``luminaire_irradiance``, point model, and whether its light reaches (p, n)): the answer is False only
        where a shadow ray is cast (some light, geometry that can occlude) and blocked."""
        q = wp.normalize(lum.rot[l])
        unshadowed, target = point_source(geo, lum, l, lum.kind[l], q, p, n)
        seen = bool(True)
        if wp.static(features.occlusion):
            if unshadowed > 0.0:
                seen = not blocked(geo, p, n, target, ray_eps(geo, p))
        value = unshadowed
        if not seen:
            value = 0.0
        return lum.weights[l] * (lum.scale[l] * value), seen

    @wp.func
    def luminaire_irradiance_seen(geo: SceneGeometry, lum: LuminaireTable, l: int, p: wp.vec3, n: wp.vec3,
                                  seen: bool) -> wp.vec3:
        """``luminaire_irradiance`` (point model) with the shadow ray's answer given: ``seen`` from
        ``luminaire_irradiance_recorded`` at the same pose (bitwise the same value, no ray)."""
        unshadowed, _target = point_source(geo, lum, l, lum.kind[l], wp.normalize(lum.rot[l]), p, n)
        value = unshadowed
        if not seen:
            value = 0.0
        return lum.weights[l] * (lum.scale[l] * value)

    if visibility == "trace":
        return luminaire_irradiance
    return luminaire_irradiance_recorded if visibility == "record" else luminaire_irradiance_seen


@kernel_factory
def make_luminaires_irradiance(features: Features, *, area: bool = False) -> wp.Function:
    """Irradiance func ``(geo, lum, first, stop, p, n) -> wp.vec3`` summed over luminaires ``first … stop − 1``
    (additive: differentiable). ``(0, lum.count)`` sums every luminaire, ``(l, l + 1)`` is luminaire ``l`` alone,
    bitwise equal to ``make_luminaire_irradiance``.

    ``area`` as for :func:`make_luminaire_irradiance`.
    """
    luminaire_irradiance = make_luminaire_irradiance(features, area=area)

    @wp.func
    def luminaires_irradiance(geo: SceneGeometry, lum: LuminaireTable, first: int, stop: int, p: wp.vec3,
                              n: wp.vec3) -> wp.vec3:
        e = wp.vec3(0.0)
        for l in range(first, stop):
            e += luminaire_irradiance(geo, lum, l, p, n)
        return e

    return luminaires_irradiance
