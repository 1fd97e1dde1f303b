"""Backward path tracing from the measuring points: the indirect illuminance (device code).

A path starts at a measuring point m with normal n (a virtual surface: it neither occludes nor reflects) and
estimates the indirect illuminance E_ind(m) = ∫ L_r(ω) cos θ dω. Directions are cosine-weighted (pdf
cos θ/π), so at each hit x of a two-sided Lambertian surface with reflectance ρ(x), lit directly by E_dir(x)
(its normal flipped toward the arriving ray), the path adds π · ρ/π · E_dir(x) times the reflectances met
before x: the k-th vertex carries throughput ρ₁⋯ρ_k and contributes ρ₁⋯ρ_k · E_dir(x_k), light reflected k
times before reaching m. A path stops when a ray escapes, after ``bounces`` vertices, or by Russian roulette
(survival probability = the largest throughput channel, at most ``RR_MAX_SURVIVAL``; survivors are divided
by it, which keeps the estimate unbiased).

**Path reuse within tiles.** Neighbouring measuring points see nearly the same hemisphere. The points are
grouped into small tiles; every point traces its own path, and every point of the tile reuses every path's
first vertex x_i (Bekaert et al. 2002, "Accelerating Path Tracing by Re-Using Paths", EGWR) with the
balance heuristic over the tile's cosine-sampling strategies: point j receives

    Σ_i c_ij · est_i,    c_ij = g_j(x_i) / Σ_k g_k(x_i),    g_k(x) = V_k(x) cos θ_k cos θ_x,k / r_k²,

where est_i is path i's own estimate (π times the radiance leaving x_i toward the side it was reached from)
and g_k / π is the area density with which point k samples x (visibility V, cosines at m_k and at x,
distance r). Only points on the side of x that path i arrived from count (the radiance of the other side is
unknown). The weights of every x sum to 1 over the tile, so each point's estimate stays unbiased, and its
variance drops up to the tile size for the cost of the connection rays. A surface average over whole tiles
equals the mean of the plain path estimates: neighbouring points of a tile are correlated.

Paths depend only on the geometry and the random numbers of (seed, point, sample), never on the luminaires,
and so do the reuse weights. The same path walk therefore serves two execution modes:

* fused, for simulation: next-event estimation on the fly, forward only; one thread per tile
  (``make_fused_kernel``, CPU: a tile's weights stay in registers/cache) or one thread per path streaming its
  reuse densities to memory plus a fixed-order reduction (``make_sample_kernel`` and ``add_contributions``,
  GPU: nothing tile-sized per thread), the same sums (bitwise on one device; CUDA's fused multiply-adds
  round the last bit differently from the CPU);
* record + evaluate (``make_record_kernel`` untaped, then ``make_path_evaluation_kernel``, differentiable):
  the vertices (position, flipped normal, throughput, path) and each path's tile weights are stored once,
  and the luminaire terms are evaluated on them; Tape gradients w.r.t. luminaire position, rotation and
  scale are then exact for the fixed paths (docs/design.md, Warp: split tracing) and a moved luminaire needs no
  re-tracing. For a Tape, the evaluation can run with ``visibility="record"`` (each shadow ray traced once, its
  answer written to a byte array) while the Tape holds the ``"read"`` launch, whose backward pass then replays
  no BVH query (Warp's adjoint otherwise re-runs every nested function's forward, shadow rays included).

**Light selection** (``Features.light_selection``, many luminaires). Next-event estimation at a vertex then
draws one positioned luminaire l from the light tree with probability pdf_l (``kernels.light_tree``) and adds
E_l / pdf_l (plus every directional light exactly) instead of the sum over all: unbiased, at a cost that
grows with log L. The uniform is the spare word of the path's random numbers for the ray that reached the
vertex, so the selection too depends only on (seed, point, sample, bounce). Recorded paths store that
uniform; their selection is drawn by ``kernels.light_tree.select_at_vertices`` (forward only) and the
differentiable evaluation reads it as fixed data: Tape gradients are those of E_l / pdf_l with l and pdf_l
held, whose mean is the gradient of the sum.
"""

from dataclasses import dataclass

import warp as wp

from kido_warp.kernels.factory import kernel_factory
from kido_warp.kernels.light_tree import select_light
from kido_warp.kernels.luminaire import VISIBILITY_MODES, make_luminaire_irradiance, make_luminaires_irradiance
from kido_warp.kernels.rays import make_closest_hit, make_occluded, ray_eps
from kido_warp.kernels.sampling import cosine_hemisphere, path_uniforms, r2_rotated, survival_probability
from kido_warp.types import Features, LightTree, LuminaireTable, SceneGeometry

wp.set_module_options({"enable_backward": False})


@dataclass(frozen=True)
class TraceOptions:
    """Sampling strategy of the path walk (part of every kernel's cache key).

    Attributes:
        first_bounce_qmc: Draw the first direction from the per-point rotated R2 sequence instead of
            independent random numbers (stratified: lower error at equal samples, still unbiased).
        rr_start: Number of vertices a path keeps before Russian roulette may end it (≥ 1).
        tile_size: Most measuring points per reuse tile (1: no path reuse).
    """

    first_bounce_qmc: bool = True
    rr_start: int = 3
    tile_size: int = 32

    def __post_init__(self) -> None:
        # rr_start ≥ 1 keeps the first ray unconditional: every point of a tile samples its first vertex with
        # the plain cosine density that the reuse weights assume.
        if self.rr_start < 1 or self.tile_size < 1:
            raise ValueError(f"rr_start and tile_size must be ≥ 1, got {self.rr_start} and {self.tile_size}")


@kernel_factory
def tile_vector(options: TraceOptions) -> type:
    """Warp vector type with one float per tile slot (the reuse weights of one path)."""
    return wp.types.vector(length=options.tile_size, dtype=float)


@kernel_factory
def make_extend_path(options: TraceOptions, features: Features = Features()) -> wp.Function:
    """Func ``(geo, seed, point, sample, bounce, pos, nrm, thr) -> (alive, pos, nrm, thr)``: one step of a path.

    From vertex (pos, nrm) with throughput thr, play Russian roulette (from vertex ``rr_start`` on), sample a
    cosine-weighted direction around nrm, trace it, and return the next vertex: its position, its geometric
    normal flipped to face the arriving ray (geometry is two-sided) and the throughput times its reflectance.
    ``alive`` is False when the path ends here (roulette or escape); the other outputs are then meaningless.
    The ray starts ``ray_eps`` off the surface along nrm, the side the path is on, so it can neither hit the
    surface it leaves nor pass through it. With ``features.cutouts`` it passes the open texels of cut-outs.
    """
    closest_hit = make_closest_hit(features)

    @wp.func
    def extend_path(geo: SceneGeometry, seed: int, point: int, sample: int, bounce: int, pos: wp.vec3,
                    nrm: wp.vec3, thr: wp.vec3):
        u = path_uniforms(seed, point, sample, bounce)
        weight = thr
        if bounce >= wp.static(options.rr_start):
            survival = survival_probability(thr)
            if u[2] >= survival:
                return False, pos, nrm, thr
            weight = thr / survival
        uv = wp.vec2(u[0], u[1])
        if wp.static(options.first_bounce_qmc):
            if bounce == 0:
                uv = r2_rotated(seed, point, sample)
        w = cosine_hemisphere(nrm, uv)
        origin = pos + nrm * ray_eps(geo, pos)
        hit, t, face, n = closest_hit(geo, origin, w, geo.ray_max)
        if not hit:
            return False, pos, nrm, thr
        if wp.dot(n, w) > 0.0:
            n = -n
        return True, origin + w * t, n, wp.cw_mul(weight, geo.reflectance[face])

    return extend_path


@kernel_factory
def make_connection_density(features: Features) -> wp.Function:
    """Func ``(geo, m, n, x, nx, test_visibility) -> float``: g(x) = V cos θ_m cos θ_x / r², the (unnormalised)
    density with which the measuring point (m, normal n) samples the path vertex x (normal nx, flipped toward
    the arriving ray); 0 behind either surface. Visibility is tested only where geometry can occlude and
    ``test_visibility`` is set (a path's own point sees its vertex by construction).
    """
    occluded = make_occluded(features)

    @wp.func
    def connection_density(geo: SceneGeometry, m: wp.vec3, n: wp.vec3, x: wp.vec3, nx: wp.vec3,
                           test_visibility: bool) -> float:
        d = x - m
        cos_m = wp.dot(n, d)
        cos_x = -wp.dot(nx, d)
        density = float(0.0)
        if cos_m > 0.0 and cos_x > 0.0:
            r2 = wp.dot(d, d)
            density = cos_m * cos_x / (r2 * r2)  # cos θ_m cos θ_x / r² with unnormalised d
            if wp.static(features.occlusion):
                if test_visibility:
                    if occluded(geo, m, n, x, ray_eps(geo, m)):
                        density = 0.0
        return density

    return connection_density


@kernel_factory
def make_tile_densities(features: Features, options: TraceOptions) -> wp.Function:
    """Func ``(geo, points, normals, tile_points, first, count, i, x, nx) -> (tile vector g, total)``.

    For the first vertex x (normal nx) of the path of slot ``i`` of the tile whose points are
    ``tile_points[first : first + count]``: every slot's connection density g_j(x) and their sum; the reuse
    weights are c_ij = g_j / total (balance heuristic; see the module docstring). Where no slot has a positive
    density (x grazes the path's own point), g is 1 at slot i and the total 1: the plain estimate.
    """
    connection_density = make_connection_density(features)
    slot_floats = tile_vector(options)

    @wp.func
    def tile_densities(geo: SceneGeometry, points: wp.array[wp.vec3], normals: wp.array[wp.vec3],
                       tile_points: wp.array[int], first: int, count: int, i: int, x: wp.vec3, nx: wp.vec3):
        g = slot_floats()
        total = float(0.0)
        for k in range(count):
            p = tile_points[first + k]
            density = connection_density(geo, points[p], normals[p], x, nx, k != i)
            g[k] = density
            total += density
        if total <= 0.0:
            g = slot_floats()
            g[i] = 1.0
            total = 1.0
        return g, total

    return tile_densities




def visibility_slots(features: Features, first: int, stop: int, directional_count: int) -> int:
    """Luminaires ``make_vertex_irradiance`` evaluates per vertex for luminaires ``first … stop − 1``: the
    entries per vertex of a visibility array. Slot s is luminaire first + s; with light selection, directional
    luminaire s of the light tree for s < ``directional_count`` and the selected luminaire in the last slot."""
    if features.light_selection:
        return (directional_count if features.has_directional else 0) + 1
    return stop - first


@wp.func
def flag(b: bool) -> wp.uint8:
    """1 for True, 0 for False."""
    value = wp.uint8(0)
    if b:
        value = wp.uint8(1)
    return value


@kernel_factory
def make_vertex_irradiance(features: Features, visibility: str = "trace") -> wp.Function:
    """Func ``(geo, lum, tree, first, stop, light, pdf, p, n) -> wp.vec3``: next-event estimate of the
    irradiance from luminaires ``first … stop − 1`` at a path vertex (p, one-sided normal n), point model.

    Without ``features.light_selection``: their exact sum. With it: E_light / pdf when the selected luminaire
    ``light`` is in the range, plus every directional luminaire of the range exactly (``light`` −1: none).
    Additive in the luminaire terms (differentiable with ``light`` and ``pdf`` held).

    ``visibility`` (``VISIBILITY_MODES``): ``"record"`` gives ``(…, p, n, seen_out, base) -> wp.vec3``, the
    same estimate, which also writes whether each evaluated luminaire's light reaches the vertex (1) or is
    shadowed (0) into ``seen_out[base + slot]`` (slots: :func:`visibility_slots`; a slot without a luminaire is
    left unwritten); ``"read"`` gives ``(…, p, n, seen, base) -> wp.vec3``, the estimate with those answers
    read instead of traced: bitwise the traced estimate at the poses they were recorded at, with no BVH query
    for a Tape's backward pass to replay.
    """
    if visibility not in VISIBILITY_MODES:
        raise ValueError(f"visibility must be one of {VISIBILITY_MODES}, got {visibility!r}")
    luminaires_irradiance = make_luminaires_irradiance(features)
    luminaire_irradiance = make_luminaire_irradiance(features)
    luminaire_recorded = make_luminaire_irradiance(features, visibility="record")
    luminaire_seen = make_luminaire_irradiance(features, visibility="read")

    @wp.func
    def vertex_irradiance(geo: SceneGeometry, lum: LuminaireTable, tree: LightTree, first: int, stop: int,
                          light: int, pdf: float, p: wp.vec3, n: wp.vec3) -> wp.vec3:
        e = wp.vec3(0.0)
        if wp.static(features.light_selection):
            if wp.static(features.has_directional):
                for i in range(tree.directional_count):
                    l = tree.directional[i]
                    if l >= first and l < stop:
                        e += luminaire_irradiance(geo, lum, l, p, n)
            if light >= first and light < stop and pdf > 0.0:
                e += luminaire_irradiance(geo, lum, light, p, n) / pdf
        else:
            e = luminaires_irradiance(geo, lum, first, stop, p, n)
        return e

    if visibility == "record":
        @wp.func
        def slot_irradiance(geo: SceneGeometry, lum: LuminaireTable, l: int, p: wp.vec3, n: wp.vec3,
                            seen: wp.array[wp.uint8], slot: int) -> wp.vec3:
            """Luminaire l's irradiance at (p, n), its shadow ray's answer written into ``seen[slot]``."""
            e, lit = luminaire_recorded(geo, lum, l, p, n)
            seen[slot] = flag(lit)
            return e
    else:
        @wp.func
        def slot_irradiance(geo: SceneGeometry, lum: LuminaireTable, l: int, p: wp.vec3, n: wp.vec3,
                            seen: wp.array[wp.uint8], slot: int) -> wp.vec3:
            """Luminaire l's irradiance at (p, n), its shadow ray's answer read from ``seen[slot]``."""
            return luminaire_seen(geo, lum, l, p, n, seen[slot] != wp.uint8(0))

    @wp.func
    def vertex_irradiance_slots(geo: SceneGeometry, lum: LuminaireTable, tree: LightTree, first: int, stop: int,
                                light: int, pdf: float, p: wp.vec3, n: wp.vec3, seen: wp.array[wp.uint8],
                                base: int) -> wp.vec3:
        e = wp.vec3(0.0)
        if wp.static(features.light_selection):
            last = int(0)  # the selected luminaire's slot
            if wp.static(features.has_directional):
                last = tree.directional_count
                for i in range(tree.directional_count):
                    l = tree.directional[i]
                    if l >= first and l < stop:
                        e += slot_irradiance(geo, lum, l, p, n, seen, base + i)
            if light >= first and light < stop and pdf > 0.0:
                e += slot_irradiance(geo, lum, light, p, n, seen, base + last) / pdf
        else:
            for l in range(first, stop):
                e += slot_irradiance(geo, lum, l, p, n, seen, base + l - first)
        return e

    return vertex_irradiance if visibility == "trace" else vertex_irradiance_slots


@kernel_factory
def make_vertex_nee(features: Features) -> wp.Function:
    """Func ``(geo, lum, tree, seed, point, sample, bounce, p, n) -> wp.vec3``: next-event estimate of every
    luminaire's irradiance at the vertex (p, n) reached by ray ``bounce`` of the path (its light selection, if
    any, drawn with that ray's spare uniform)."""
    vertex_irradiance = make_vertex_irradiance(features)

    @wp.func
    def vertex_nee(geo: SceneGeometry, lum: LuminaireTable, tree: LightTree, seed: int, point: int,
                   sample: int, bounce: int, p: wp.vec3, n: wp.vec3) -> wp.vec3:
        light = int(-1)
        pdf = float(0.0)
        if wp.static(features.light_selection):
            light, pdf = select_light(tree, p, n, path_uniforms(seed, point, sample, bounce)[3])
        return vertex_irradiance(geo, lum, tree, 0, lum.count, light, pdf, p, n)

    return vertex_nee


@kernel_factory
def make_path_continuation(features: Features, options: TraceOptions) -> wp.Function:
    """Func ``(geo, lum, tree, seed, point, sample, bounces, pos, nrm, thr) -> wp.vec3``: a path's estimate
    from its first vertex (pos, nrm, throughput thr) on: next-event estimation there and at every later vertex.

    Channels follow ``kido_warp.types`` (lux via ``lum.lux_weights``).
    """
    extend_path = make_extend_path(options, features)
    vertex_nee = make_vertex_nee(features)

    @wp.func
    def path_continuation(geo: SceneGeometry, lum: LuminaireTable, tree: LightTree, seed: int, point: int,
                          sample: int, bounces: int, pos: wp.vec3, nrm: wp.vec3, thr: wp.vec3) -> wp.vec3:
        e = wp.cw_mul(thr, vertex_nee(geo, lum, tree, seed, point, sample, 0, pos, nrm))
        for bounce in range(1, bounces):
            alive, pos, nrm, thr = extend_path(geo, seed, point, sample, bounce, pos, nrm, thr)
            if not alive:
                break
            e += wp.cw_mul(thr, vertex_nee(geo, lum, tree, seed, point, sample, bounce, pos, nrm))
        return e

    return path_continuation


@kernel_factory
def make_path_contribution(features: Features, options: TraceOptions) -> wp.Function:
    """Func ``(geo, lum, tree, points, normals, tile_points, first, count, i, seed, sample, bounces) -> tile vector``.

    Traces sample ``sample`` of the point in slot ``i`` of the tile ``tile_points[first : first + count]`` and
    returns what it adds to each slot's estimate [lx]: c_ij · est_i (all zero if the first ray escapes).
    """
    extend_path = make_extend_path(options, features)
    path_continuation = make_path_continuation(features, options)
    tile_densities = make_tile_densities(features, options)
    slot_floats = tile_vector(options)

    @wp.func
    def path_contribution(geo: SceneGeometry, lum: LuminaireTable, tree: LightTree, points: wp.array[wp.vec3],
                          normals: wp.array[wp.vec3], tile_points: wp.array[int], first: int, count: int, i: int,
                          seed: int, sample: int, bounces: int):
        p = tile_points[first + i]
        alive, x, nx, thr = extend_path(geo, seed, p, sample, 0, points[p], normals[p], wp.vec3(1.0))
        c = slot_floats()
        if alive:
            est = wp.dot(path_continuation(geo, lum, tree, seed, p, sample, bounces, x, nx, thr), lum.lux_weights)
            if wp.static(options.tile_size > 1):
                g, total = tile_densities(geo, points, normals, tile_points, first, count, i, x, nx)
                c = g * (est / total)  # the products of trace_samples + add_contributions: bitwise equal on the CPU
            else:
                c[0] = est
        return c

    return path_contribution


@kernel_factory
def make_fused_kernel(features: Features, options: TraceOptions) -> wp.Kernel:
    """Kernel adding per-sample indirect illuminance estimates [lx] and their squares, one thread per tile.

    Launch with ``dim = tile_count``: thread t traces samples first_sample … first_sample + samples − 1 of every
    point of tile ``tile0 + t`` (its points are ``tile_points[tile_bounds[tile] : tile_bounds[tile + 1]]``) and
    adds the sums into rows r ∈ [start, stop) of ``sum_out`` and ``sumsq_out`` (float64). For the CPU, where a
    launch runs its threads one after another.
    """
    path_contribution = make_path_contribution(features, options)
    slot_floats = tile_vector(options)
    slot_doubles = wp.types.vector(length=options.tile_size, dtype=wp.float64)

    @wp.kernel(enable_backward=False, module="unique")
    def trace_fused(
        # Scene:
        geo: SceneGeometry,
        lum: LuminaireTable,
        tree: LightTree,
        points: wp.array[wp.vec3],
        normals: wp.array[wp.vec3],
        tile_bounds: wp.array[int],
        tile_points: wp.array[int],
        # Params:
        seed: int,
        bounces: int,
        first_sample: int,
        samples: int,
        tile0: int,
        start: int,
        stop: int,
        # Out:
        sum_out: wp.array[wp.float64],
        sumsq_out: wp.array[wp.float64],
    ):
        t = tile0 + wp.tid()
        first = tile_bounds[t]
        count = tile_bounds[t + 1] - first
        s1 = slot_doubles()
        s2 = slot_doubles()
        for k in range(first_sample, first_sample + samples):
            e = slot_floats()
            for i in range(count):
                e += path_contribution(geo, lum, tree, points, normals, tile_points, first, count, i, seed, k,
                                       bounces)
            for j in range(count):
                ej = wp.float64(e[j])
                s1[j] = s1[j] + ej
                s2[j] = s2[j] + ej * ej
        for j in range(count):
            row = tile_points[first + j]
            if row >= start and row < stop:
                sum_out[row] = sum_out[row] + s1[j]
                sumsq_out[row] = sumsq_out[row] + s2[j]

    return trace_fused


@kernel_factory
def make_sample_kernel(features: Features, options: TraceOptions) -> wp.Kernel:
    """Kernel writing every path's reuse densities and estimate scale, one thread per path (for GPUs).

    Launch with ``dim = (samples, tile_count, tile_size)``: thread (s, t, i) traces sample first_sample + s of
    slot i of tile ``tile0 + t``; with q_j slot j's position in ``tile_points`` and q0 = ``tile_bounds[tile0]``,
    it writes g_j(x_i) into ``density_out[s, q_j − q0, i]`` for each slot j and est_i / Σ_j g_j into
    ``scale_out[s, q_i − q0]`` (0 when the first ray escapes; the densities are then left unwritten).
    ``add_contributions`` then sums c_ij · est_i = g_j · scale_i over i in a fixed order (no atomics: bitwise
    reproducible; on the CPU bitwise equal to ``make_fused_kernel``). Nothing tile-sized is held per thread: the
    densities stream to memory as the connection rays return.
    """
    extend_path = make_extend_path(options, features)
    path_continuation = make_path_continuation(features, options)
    connection_density = make_connection_density(features)

    @wp.kernel(enable_backward=False, module="unique")
    def trace_samples(
        # Scene:
        geo: SceneGeometry,
        lum: LuminaireTable,
        tree: LightTree,
        points: wp.array[wp.vec3],
        normals: wp.array[wp.vec3],
        tile_bounds: wp.array[int],
        tile_points: wp.array[int],
        # Params:
        seed: int,
        bounces: int,
        first_sample: int,
        tile0: int,
        # Out:
        density_out: wp.array3d[float],
        scale_out: wp.array2d[float],
    ):
        s, t, i = wp.tid()
        first = tile_bounds[tile0 + t]
        count = tile_bounds[tile0 + t + 1] - first
        if i >= count:
            return
        q0 = tile_bounds[tile0]
        p = tile_points[first + i]
        sample = first_sample + s
        alive, x, nx, thr = extend_path(geo, seed, p, sample, 0, points[p], normals[p], wp.vec3(1.0))
        scale = float(0.0)
        if alive:
            est = wp.dot(path_continuation(geo, lum, tree, seed, p, sample, bounces, x, nx, thr), lum.lux_weights)
            total = float(1.0)
            if wp.static(options.tile_size > 1):
                total = float(0.0)
                for k in range(count):
                    pk = tile_points[first + k]
                    density = connection_density(geo, points[pk], normals[pk], x, nx, k != i)
                    density_out[s, first + k - q0, i] = density
                    total += density
                if total <= 0.0:  # as make_tile_densities: x grazes the path's own point, keep the plain estimate
                    total = 1.0
                    density_out[s, first + i - q0, i] = 1.0
            else:
                density_out[s, first - q0, 0] = 1.0
            scale = est / total
        scale_out[s, first + i - q0] = scale

    return trace_samples


@wp.kernel
def add_contributions(
    # Scene:
    tile_bounds: wp.array[int],
    tile_points: wp.array[int],
    point_tile: wp.array[int],
    # In:
    density: wp.array3d[float],
    scale: wp.array2d[float],
    q0: int,
    start: int,
    stop: int,
    # Out:
    sum_out: wp.array[wp.float64],
    sumsq_out: wp.array[wp.float64],
):
    """Per-sample estimates Σ_i g_j(x_i) · scale_i from ``trace_samples``, added to the running sums of rows in
    [start, stop).

    Launch with one thread per slot position q − q0 covered by the densities.
    """
    q = q0 + wp.tid()
    row = tile_points[q]
    if row < start or row >= stop:
        return
    t = point_tile[row]
    first = tile_bounds[t]
    count = tile_bounds[t + 1] - first
    s1 = wp.float64(0.0)
    s2 = wp.float64(0.0)
    for s in range(density.shape[0]):
        e = float(0.0)
        for i in range(count):
            scale_i = scale[s, first + i - q0]
            if scale_i != 0.0:  # densities of escaped paths are not written
                e += density[s, q - q0, i] * scale_i
        ed = wp.float64(e)
        s1 += ed
        s2 += ed * ed
    sum_out[row] = sum_out[row] + s1
    sumsq_out[row] = sumsq_out[row] + s2


@kernel_factory
def make_record_kernel(features: Features, options: TraceOptions, store: bool) -> wp.Kernel:
    """Kernel walking the paths k = 0 … samples − 1 of every point without evaluating any luminaire.

    Launch with ``dim = (tile_count, tile_size, samples)``; thread (t, i, k) walks sample k of the point in
    slot i of tile t (if the tile has that slot), path row ``point * samples + k``. With ``store`` False it
    writes each path's vertex count into ``vertex_count_out``; with ``store`` True it writes the path's reuse
    weights into ``path_weights_out`` and its vertices at rows ``vertex_start[path] …`` (an exclusive scan of
    the counts) of the ``vertex_*_out`` arrays (``vertex_uniform_out``: the light-selection uniform of each
    vertex, only with ``features.light_selection``). The paths are those of the fused kernel with first_sample 0.
    """
    extend_path = make_extend_path(options, features)
    tile_densities = make_tile_densities(features, options)
    slot_floats = tile_vector(options)

    @wp.kernel(enable_backward=False, module="unique")
    def record_paths(
        # Scene:
        geo: SceneGeometry,
        points: wp.array[wp.vec3],
        normals: wp.array[wp.vec3],
        tile_bounds: wp.array[int],
        tile_points: wp.array[int],
        # Params:
        seed: int,
        bounces: int,
        samples: int,
        vertex_start: wp.array[int],
        # Out:
        vertex_count_out: wp.array[int],
        path_weights_out: wp.array[slot_floats],
        vertex_pos_out: wp.array[wp.vec3],
        vertex_normal_out: wp.array[wp.vec3],
        vertex_throughput_out: wp.array[wp.vec3],
        vertex_path_out: wp.array[int],
        vertex_uniform_out: wp.array[float],
    ):
        t, i, k = wp.tid()
        first = tile_bounds[t]
        count = tile_bounds[t + 1] - first
        if i >= count:
            return
        p = tile_points[first + i]
        path = p * samples + k
        alive, pos, nrm, thr = extend_path(geo, seed, p, k, 0, points[p], normals[p], wp.vec3(1.0))
        if wp.static(store):
            if alive:
                g, total = tile_densities(geo, points, normals, tile_points, first, count, i, pos, nrm)
                path_weights_out[path] = g / total
        vertices = int(0)
        bounce = int(0)
        while alive:
            if wp.static(store):
                row = vertex_start[path] + vertices
                vertex_pos_out[row] = pos
                vertex_normal_out[row] = nrm
                vertex_throughput_out[row] = thr
                vertex_path_out[row] = path
                if wp.static(features.light_selection):
                    vertex_uniform_out[row] = path_uniforms(seed, p, k, vertices)[3]  # as make_vertex_nee
            vertices += 1
            bounce += 1
            if bounce >= bounces:
                break
            alive, pos, nrm, thr = extend_path(geo, seed, p, k, bounce, pos, nrm, thr)
        if wp.static(not store):
            vertex_count_out[path] = vertices

    return record_paths


@kernel_factory
def make_path_evaluation_kernel(features: Features, options: TraceOptions, differentiable: bool,
                                visibility: str = "trace") -> wp.Kernel:
    """Kernel evaluating the luminaire terms on recorded paths: every vertex adds
    ``weight · c_j · lux(throughput ∘ E_dir(vertex))`` to each point j of its path's tile, c_j being the path's
    reuse weights and E_dir the light of luminaires ``first … stop − 1`` (``make_vertex_irradiance``: with
    ``features.light_selection``, of the vertex's recorded selection ``vertex_light``, ``vertex_pdf``).

    Launch with ``dim = vertex_count``. Vertex v of sample k's path (path row ``point * samples + k``) adds to
    ``e_out[k * sample_stride + j]``: with ``sample_stride = 0`` and ``weight = 1/samples``, ``e_out[j]`` receives
    the mean indirect illuminance [lx] of the recorded paths; with ``sample_stride = point_count`` and
    ``weight = 1``, row block k receives sample k's estimate of every point, exactly the fused tracer's sample k
    restricted to those luminaires (float32 rounding apart). Only the luminaire terms are evaluated here, so with
    ``differentiable`` a Tape over this launch gives exact gradients w.r.t. the ``LuminaireTable`` arrays for
    the fixed paths.

    ``visibility``: ``"record"`` (forward only) also writes the shadow rays' answers into ``seen`` (``slots``
    entries per vertex of the launch, :func:`visibility_slots`); ``"read"`` takes them from ``seen`` instead of
    tracing, so that a Tape's backward pass replays no BVH query: record the launch with ``"read"`` on the Tape
    and run it with ``"record"`` (the same values). With ``"trace"`` ``seen`` and ``slots`` are unused.
    """
    if visibility not in VISIBILITY_MODES or (visibility == "record" and differentiable):
        raise ValueError(f"visibility {visibility!r} (differentiable {differentiable}): one of {VISIBILITY_MODES}, "
                         "'record' forward only")
    irradiance = make_vertex_irradiance(features, visibility)  # point model at path vertices, as the tracer's NEE
    slot_floats = tile_vector(options)

    @wp.kernel(enable_backward=differentiable, module="unique")
    def evaluate_paths(
        # Scene:
        geo: SceneGeometry,
        lum: LuminaireTable,
        tree: LightTree,
        first: int,
        stop: int,
        tile_bounds: wp.array[int],
        tile_points: wp.array[int],
        point_tile: wp.array[int],
        # In:
        path_weights: wp.array[slot_floats],
        vertex_pos: wp.array[wp.vec3],
        vertex_normal: wp.array[wp.vec3],
        vertex_throughput: wp.array[wp.vec3],
        vertex_path: wp.array[int],
        vertex_light: wp.array[int],
        vertex_pdf: wp.array[float],
        seen: wp.array[wp.uint8],
        slots: int,
        samples: int,
        sample_stride: int,
        weight: float,
        # Out:
        e_out: wp.array[float],
    ):
        v = wp.tid()
        path = vertex_path[v]
        point = path // samples
        row = (path - point * samples) * sample_stride
        t = point_tile[point]
        first_member = tile_bounds[t]
        c = path_weights[path]
        light = int(-1)
        pdf = float(0.0)
        if wp.static(features.light_selection):  # the arrays are dummies otherwise
            light = vertex_light[v]
            pdf = vertex_pdf[v]
        if wp.static(visibility != "trace"):
            e_dir = irradiance(geo, lum, tree, first, stop, light, pdf, vertex_pos[v], vertex_normal[v], seen,
                               v * slots)
        else:
            e_dir = irradiance(geo, lum, tree, first, stop, light, pdf, vertex_pos[v], vertex_normal[v])
        e = weight * wp.dot(wp.cw_mul(vertex_throughput[v], e_dir), lum.lux_weights)
        count = tile_bounds[t + 1] - first_member
        for j in range(wp.static(options.tile_size)):  # unrolled: an index-dependent body in a dynamic loop
            if j < count:  # would be replayed wrongly by the backward pass (docs/design.md, Warp: dynamic loops)
                wp.atomic_add(e_out, row + tile_points[first_member + j], c[j] * e)

    return evaluate_paths
