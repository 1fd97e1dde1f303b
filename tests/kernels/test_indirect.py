"""Indirect light (kido_warp.indirect, kernels.trace) against analytic answers, brute force and finite differences.

Monte Carlo tolerances are stated with their sample counts; estimates are compared in units of their own
standard error where the exact answer is known only to within sampling noise.
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace

import numpy as np
import pytest
import trimesh
import warp as wp
from build_scenes import CIE171_CUBE_FLUX_LM, cie171_cube
from conftest import DEVICES

from kido_warp import indirect
from kido_warp.device_scene import DeviceScene
from kido_warp.indirect import IndirectTracer, PathCache, reuse_tiles, surface_stderr
from kido_warp.kernels.trace import TraceOptions, make_extend_path
from kido_warp.light import LightEvaluator
from kido_warp.scene.builder import SceneBuilder
from kido_warp.scene.model import Scene
from kido_warp.types import SceneGeometry

CUBE_FLUX_LM = CIE171_CUBE_FLUX_LM
CUBE_AREA_M2 = 6 * 4.0**2
CUBE_GRID = 12
"""Points per face side in the CIE 171 5.8 cube: 6 × 144 points."""
CIE171_TOL = 0.01
"""CIE 171:2006 5.8 acceptance demanded here: 1 % on the area-average total illuminance."""
CUBE_MC_STDERR_MAX = 0.0025
"""The cube runs take enough samples that the relative standard error of the average is ≤ 0.25 %: a 1 %
deviation is then ≥ 4 standard errors, so the 1 % test is sharp, not luck."""
MIDPOINT_RULE_TOL = 0.0025
"""Midpoint rule of the direct illuminance I·h/r³ on a 12 × 12 grid per face: the average over the points
exceeds the exact Φ/A by 0.17 % (computed in float64); allowed 0.25 %."""
Z_MAX = 4.5
"""Largest accepted deviation in standard errors for a single Monte Carlo comparison (p ≈ 7e-6)."""
FLOAT32_RTOL = 2e-5
"""Sums of a few thousand float32 terms in different orders (atomics vs per-thread sums): ~1e-7 × √terms."""


def cube(rho: float, n: int = CUBE_GRID) -> Scene:
    """CIE 171:2006 5.8: closed 4 m cube of reflectance ρ, isotropic 10,000 lm at its centre, n² points per face."""
    return cie171_cube(rho, resolution=n)


def run_indirect(scene: Scene | DeviceScene, *, samples: int, bounces: int, seed: int = 0,
                 options: TraceOptions = TraceOptions()) -> tuple[np.ndarray, np.ndarray, IndirectTracer]:
    """Mean indirect illuminance [lx] and its standard error per point, with the tracer used."""
    ds = scene if isinstance(scene, DeviceScene) else DeviceScene.from_scene(scene, device="cpu", bounces=bounces)
    tracer = IndirectTracer(ds, bounces=bounces, seed=seed, options=options)
    s1, s2 = (wp.zeros(ds.point_count, dtype=wp.float64, device=ds.device) for _ in range(2))
    tracer.accumulate(0, samples, 0, ds.point_count, s1, s2)
    mean = s1.numpy() / samples
    var = np.maximum(s2.numpy() / samples - mean**2, 0.0) * samples / (samples - 1)
    return mean, np.sqrt(var / samples), tracer


def direct_lux(ds: DeviceScene) -> np.ndarray:
    return LightEvaluator(ds, bounces=0, seed=0).direct_lux()


def average_stderr(stderr: np.ndarray, tracer: IndirectTracer) -> float:
    return tracer.tiles.surface_stderr(stderr, slice(0, len(stderr)))


# CIE 171:2006 case 5.8 and the bounce cap


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize(("rho", "samples"), [(0.5, 64), (0.9, 512), (0.95, 512)])
def test_cie171_cube_total(rho: float, samples: int, device: str) -> None:
    """Area average over all interior faces: direct Φ/A, total Φ/((1 − ρ)A) (paths average ~20 bounces at 0.95:
    a cap of 200 truncates a fraction 0.95^200 ≈ 4e-5 of the light)."""
    ds = DeviceScene.from_scene(cube(rho), device=device, bounces=200)
    e_ind, stderr, tracer = run_indirect(ds, samples=samples, bounces=200)
    e_dir = direct_lux(ds)
    exact_dir = CUBE_FLUX_LM / CUBE_AREA_M2
    assert abs(e_dir.mean() / exact_dir - 1) < MIDPOINT_RULE_TOL
    total = e_dir.mean() + e_ind.mean()
    exact = CUBE_FLUX_LM / ((1 - rho) * CUBE_AREA_M2)
    assert average_stderr(stderr, tracer) < CUBE_MC_STDERR_MAX * exact
    assert abs(total / exact - 1) < CIE171_TOL, (total, exact)
    assert np.all(np.isfinite(e_ind)) and np.all(e_ind > 0)


@pytest.mark.parametrize(("rho", "bounces"), [(0.9, 1), (0.9, 3), (1.0, 5)])
def test_bounce_cap_truncates_the_series(rho: float, bounces: int) -> None:
    """With at most D reflections the k-th reflection adds ρ^k Φ/A to the cube's average (all reflected flux
    lands on the faces again), so the indirect average is Σ_{k=1..D} ρ^k Φ/A; ρ = 1 gives D·Φ/A."""
    e_ind, stderr, tracer = run_indirect(cube(rho, n=8), samples=128, bounces=bounces)
    exact = sum(rho**k for k in range(1, bounces + 1)) * CUBE_FLUX_LM / CUBE_AREA_M2
    z = (e_ind.mean() - exact) / average_stderr(stderr, tracer)
    assert abs(z) < Z_MAX, (e_ind.mean(), exact)


def test_reflectance_one_enclosure_terminates_finite() -> None:
    """ρ = 1 with a cap of 1000: the exact answer grows with the cap, but roulette (survival ≤ 0.95) ends every
    path after ~20 vertices on average: finite estimates in bounded time."""
    start = time.perf_counter()
    e_ind, stderr, _ = run_indirect(cube(1.0, n=4), samples=16, bounces=1000)
    assert time.perf_counter() - start < 60.0
    assert np.all(np.isfinite(e_ind)) and np.all(np.isfinite(stderr)) and np.all(e_ind > 0)


def test_no_indirect_work_without_reflectance_or_bounces() -> None:
    for rho, bounces in [(0.0, 5), (0.5, 0)]:
        ds = DeviceScene.from_scene(cube(rho, n=2), device="cpu", bounces=bounces)
        tracer = IndirectTracer(ds, bounces=bounces, seed=0)
        assert not tracer.active
        s1, s2 = wp.zeros(ds.point_count, dtype=wp.float64), wp.zeros(ds.point_count, dtype=wp.float64)
        tracer.accumulate(0, 8, 0, ds.point_count, s1, s2)
        assert not s1.numpy().any() and not s2.numpy().any()
    with pytest.raises(ValueError, match="bounces"):
        IndirectTracer(ds, bounces=1001, seed=0)


# Any orientation: the integrating sphere


def test_integrating_sphere_any_orientation() -> None:
    """Inside a closed sphere of reflectance ρ lit by a central isotropic source, the reflected radiance is
    uniform, so every point, whatever its position and orientation (horizontal normals of a cylinder grid,
    tilted, up, down), receives the indirect illuminance ρΦ/((1 − ρ)A) (an icosphere of 1280 faces: its
    direct light varies by < 0.5 % over the facets, well inside the tolerance)."""
    rho, radius, flux = 0.6, 2.0, 5000.0
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=radius)
    b = SceneBuilder().add_mesh(sphere, rho, name="sphere")
    b.add_point_light("source", (0.0, 0.0, 0.0), flux / (4 * np.pi))
    b.add_cyl_grid("kido_cyl_activity_person", (0.3, -1.2, -0.2), 1.2, 0.3, (8, 3))
    b.add_rect_grid("kido_rect_workspace_tilted", (-1.0, -0.5, 0.5), (-0.2, 0.3, 0.5), (-1.0, -0.5, -0.3), (3, 3))
    b.add_rect_grid("kido_rect_ceiling_down", (0.5, 1.0, -0.5), (0.5, 1.0, 0.5), (1.2, 1.0, -0.5), (3, 3))
    scene = b.build()
    e_ind, stderr, _ = run_indirect(scene, samples=4096, bounces=60)
    exact = rho * flux / ((1 - rho) * sphere.area)
    SPHERE_FACET_TOL = 0.005  # the polyhedral sphere's deviation from uniform radiance (see docstring)
    error = np.abs(e_ind - exact) - SPHERE_FACET_TOL * exact
    assert np.all(error < Z_MAX * stderr), (e_ind / exact - 1, stderr / exact)
    assert np.all(stderr < 0.01 * exact)  # 4096 samples make the per-point test sharper than 1 %


# Rays: brute force, two-sidedness, no leaks


def _brute_force_hits(vertices: np.ndarray, triangles: np.ndarray, origins: np.ndarray, dirs: np.ndarray):
    """First hit distance and face of each ray against every triangle (Möller–Trumbore, float64, two-sided)."""
    a, b, c = (vertices[triangles[:, i]] for i in range(3))
    e1, e2 = b - a, c - a
    pvec = np.cross(dirs[:, None, :], e2[None])
    det = np.einsum("tj,rtj->rt", e1, pvec)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        tvec = origins[:, None, :] - a[None]
        u = np.einsum("rtj,rtj->rt", tvec, pvec) * inv
        qvec = np.cross(tvec, e1[None])
        v = np.einsum("rj,rtj->rt", dirs, qvec) * inv
        t = np.einsum("tj,rtj->rt", e2, qvec) * inv
    ok = (np.abs(det) > 1e-12) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    t = np.where(ok, t, np.inf)
    return t.min(axis=1), t.argmin(axis=1)


def _office() -> Scene:
    b = SceneBuilder().add_room((6.0, 3.0, 4.0), floor=(0.2, 0.3, 0.4), walls=0.6, ceiling=0.8)
    for x, z in [(1.5, 1.0), (4.5, 1.0), (1.5, 3.0), (4.5, 3.0)]:
        b.add_box((x - 0.8, 0.72, z - 0.4), (x + 0.8, 0.75, z + 0.4), (0.5, 0.4, 0.3), name=f"desk_{x}_{z}")
    b.add_box((5.4, 0.0, 1.6), (5.95, 2.0, 2.4), 0.7, name="cupboard")
    b.add_point_light("lamp", (3.0, 2.8, 2.0), 500.0)
    b.add_rect_grid("kido_rect_workspace_plane", (0.1, 0.8, 3.9), (5.9, 0.8, 3.9), (0.1, 0.8, 0.1), (8, 6))
    return b.build()


_extend_path = make_extend_path(TraceOptions())


@wp.kernel(enable_backward=False)
def _step_kernel(geo: SceneGeometry, points: wp.array(dtype=wp.vec3), normals: wp.array(dtype=wp.vec3),
                 alive_out: wp.array(dtype=int), pos_out: wp.array(dtype=wp.vec3),
                 nrm_out: wp.array(dtype=wp.vec3), thr_out: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    alive, pos, nrm, thr = _extend_path(geo, 7, i, 0, 1, points[i], normals[i], wp.vec3(1.0, 0.5, 0.25))
    alive_out[i] = wp.where(alive, 1, 0)
    pos_out[i] = pos
    nrm_out[i] = nrm
    thr_out[i] = thr


def test_path_step_matches_brute_force() -> None:
    """One path step from random points with random normals: the hit is the brute-force first hit along the
    sampled direction, its normal faces the arriving ray, and the throughput picks up that face's reflectance."""
    scene = _office()
    rng = np.random.default_rng(3)
    lo, hi = scene.bounds()
    count = 2000
    points = lo + (hi - lo) * rng.uniform(0.02, 0.98, size=(count, 3))
    normals = rng.normal(size=(count, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    scene.surfaces[0] = replace(scene.surfaces[0], points=points, normals=normals, resolution=(count, 1))
    ds = DeviceScene.from_scene(scene, device="cpu", bounces=1)
    outs = [wp.zeros(count, dtype=int)] + [wp.zeros(count, dtype=wp.vec3) for _ in range(3)]
    wp.launch(_step_kernel, dim=count, inputs=[ds.geometry, ds.points, ds.normals], outputs=outs)
    alive, pos, nrm, thr = (o.numpy().astype(np.float64) for o in outs)
    assert alive.all()  # a closed room: every ray hits
    origins = ds.points.numpy().astype(np.float64)
    dirs = pos - origins
    dist = np.linalg.norm(dirs, axis=1)
    dirs /= dist[:, None]
    assert np.all(np.einsum("ij,ij->i", dirs, normals) > 0)  # the direction leaves into the normal's hemisphere
    t, face = _brute_force_hits(scene.vertices - ds.origin, scene.triangles, origins, dirs)
    np.testing.assert_allclose(dist, t, rtol=0, atol=2e-5)  # the offset origin: ≤ 1e-5 m, plus float32
    tri = (scene.vertices - ds.origin)[scene.triangles[face]]
    face_normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    face_normal /= np.linalg.norm(face_normal, axis=1, keepdims=True)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", nrm, face_normal)), 1.0, atol=1e-5)
    assert np.all(np.einsum("ij,ij->i", nrm, dirs) < 0)  # flipped toward the arriving ray
    np.testing.assert_allclose(thr, scene.reflectance[face] * [1.0, 0.5, 0.25], rtol=1e-6)


def test_bvh_hit_distances_match_brute_force() -> None:
    """``mesh_query_ray`` on the device scene's BVH against brute-force intersection of random rays."""
    scene = _office()
    ds = DeviceScene.from_scene(scene, device="cpu", bounces=1)
    rng = np.random.default_rng(4)
    lo, hi = scene.bounds()
    origins = (lo + (hi - lo) * rng.uniform(0.01, 0.99, size=(3000, 3)) - ds.origin).astype(np.float32)
    dirs = rng.normal(size=(3000, 3))
    dirs = (dirs / np.linalg.norm(dirs, axis=1, keepdims=True)).astype(np.float32)
    t = wp.zeros(3000, dtype=float)
    face = wp.zeros(3000, dtype=int)
    wp.launch(_cast_kernel, dim=3000, inputs=[ds.geometry, wp.array(origins, dtype=wp.vec3),
                                              wp.array(dirs, dtype=wp.vec3)], outputs=[t, face])
    t_ref, face_ref = _brute_force_hits(scene.vertices - ds.origin, scene.triangles, origins.astype(np.float64),
                                        dirs.astype(np.float64))
    np.testing.assert_allclose(t.numpy(), t_ref, rtol=1e-5, atol=1e-6)
    same = face.numpy() == face_ref
    assert same.mean() > 0.99  # the rest: rays through a shared edge of two triangles (either is right)


@wp.kernel(enable_backward=False)
def _cast_kernel(geo: SceneGeometry, origins: wp.array(dtype=wp.vec3), dirs: wp.array(dtype=wp.vec3),
                 t_out: wp.array(dtype=float), face_out: wp.array(dtype=int)):
    i = wp.tid()
    hit = wp.mesh_query_ray(geo.mesh, origins[i], dirs[i], geo.ray_max)
    t_out[i] = wp.where(hit.result, hit.t, -1.0)
    face_out[i] = wp.where(hit.result, hit.face, -1)


def test_no_light_leaks_through_a_zero_thickness_wall() -> None:
    """Two rooms share one single-sided quad as their wall; the light is in room A. Every path from room B
    stays in room B (rays leave a vertex on its side) and no vertex there sees the light: exactly 0."""
    b = SceneBuilder().add_room((4.0, 3.0, 4.0), floor=0.8, walls=0.8, ceiling=0.8, name="a")
    b.add_room((4.0, 3.0, 4.0), (4.0, 0.0, 0.0), floor=0.8, walls=0.8, ceiling=0.8, name="b")
    b.add_point_light("lamp", (2.0, 2.0, 2.0), 1000.0)
    b.add_rect_grid("kido_rect_workspace_b", (4.0, 0.0, 4.0), (8.0, 0.0, 4.0), (4.0, 0.0, 0.0), (6, 6))
    b.add_rect_grid("kido_rect_wall_b", (4.0, 0.0, 4.0), (4.0, 0.0, 0.0), (4.0, 3.0, 4.0), (6, 6))  # on the wall
    e_ind, _, _ = run_indirect(b.build(), samples=64, bounces=20)
    assert not e_ind.any()


def test_points_on_geometry_do_not_self_intersect() -> None:
    """A work plane lying exactly on the floor gets the same indirect light as one 1 mm above it (same seed:
    the same directions from origins 1 mm apart), so no ray hits the floor it starts on."""
    def room(height: float) -> Scene:
        b = SceneBuilder().add_room((4.0, 3.0, 4.0), floor=0.3, walls=0.6, ceiling=0.8)
        b.add_point_light("lamp", (2.0, 2.5, 2.0), 1000.0)
        return b.add_rect_grid("kido_rect_workspace_floor", (0.1, height, 3.9), (3.9, height, 3.9),
                               (0.1, height, 0.1), (6, 6)).build()

    on, stderr, _ = run_indirect(room(0.0), samples=256, bounces=5)
    above, _, _ = run_indirect(room(1e-3), samples=256, bounces=5)
    np.testing.assert_allclose(on, above, rtol=0.01)
    assert np.all(stderr < 0.1 * on)


# Statistics: independence, convergence rate, chunking


def _convergence_slope(ds: DeviceScene, options: TraceOptions, seeds: tuple[int, int]) -> float:
    """Slope of log RMS(mean_a − mean_b) over log N for two independent runs, N = 16 … 1024."""
    counts = 2 ** np.arange(4, 11)
    runs = []
    for seed in seeds:
        tracer = IndirectTracer(ds, bounces=8, seed=seed, options=options)
        s1, s2 = (wp.zeros(ds.point_count, dtype=wp.float64) for _ in range(2))
        means, done = [], 0
        for n in counts:
            tracer.accumulate(done, int(n) - done, 0, ds.point_count, s1, s2)
            done = int(n)
            means.append(s1.numpy() / n)
        runs.append(np.array(means))
    rms = np.sqrt(np.mean((runs[0] - runs[1]) ** 2, axis=1))
    return float(np.polyfit(np.log(counts), np.log(rms), 1)[0])


def test_error_falls_as_one_over_sqrt_n() -> None:
    """Independent samples: the RMS difference of two runs over 120 fixed points falls as N^−½ (pure Monte Carlo:
    slope −0.51 ± 0.025 over 6 seed pairs measured; tolerance 3σ). Stratified first bounces and path reuse
    (the defaults) converge at least as fast (measured −0.55 ± 0.05); no slope above −0.4 (a repeating
    random stream would give 0)."""
    b = SceneBuilder().add_room((5.0, 3.0, 4.0), floor=0.3, walls=0.7, ceiling=0.8)
    b.add_point_light("lamp", (2.0, 2.5, 1.5), 800.0)
    b.add_rect_grid("kido_rect_workspace_plane", (0.2, 0.8, 3.8), (4.8, 0.8, 3.8), (0.2, 0.8, 0.2), (12, 10))
    ds = DeviceScene.from_scene(b.build(), device="cpu", bounces=8)
    plain = _convergence_slope(ds, TraceOptions(first_bounce_qmc=False, tile_size=1), (1, 2))
    assert abs(plain + 0.5) < 0.08, plain
    default = _convergence_slope(ds, TraceOptions(), (3, 4))
    assert -0.75 < default < -0.4, default


def test_chunked_and_threaded_launches_are_bitwise_identical(monkeypatch: pytest.MonkeyPatch) -> None:
    scene = _office()
    ds = DeviceScene.from_scene(scene, device="cpu", bounces=4)
    tracer = IndirectTracer(ds, bounces=4, seed=9)
    n = ds.point_count

    def sums(ranges: list[tuple[int, int]], threads: int = 1) -> tuple[np.ndarray, np.ndarray]:
        s1, s2 = wp.zeros(n, dtype=wp.float64), wp.zeros(n, dtype=wp.float64)
        with ThreadPoolExecutor(threads) as pool:
            for future in [pool.submit(tracer.accumulate, 0, 16, a, b, s1, s2) for a, b in ranges]:
                future.result()
        return s1.numpy(), s2.numpy()

    whole = sums([(0, n)])
    per_path = IndirectTracer(ds, bounces=4, seed=9, per_path=True)  # the CUDA launch shape, run on the CPU
    s1, s2 = wp.zeros(n, dtype=wp.float64), wp.zeros(n, dtype=wp.float64)
    per_path.accumulate(0, 16, 0, n, s1, s2)
    per_path.accumulate(0, 16, 5, 29, s1, s2)  # a chunk adds to its rows only
    expected = whole[0].copy()
    expected[5:29] *= 2
    np.testing.assert_array_equal(s1.numpy(), expected)
    monkeypatch.setattr(indirect, "CUDA_BUFFER_BYTES", 1)  # one sample per launch: same sums, same order
    s1, s2 = wp.zeros(n, dtype=wp.float64), wp.zeros(n, dtype=wp.float64)
    per_path.accumulate(0, 16, 0, n, s1, s2)
    np.testing.assert_array_equal(s1.numpy(), whole[0])
    np.testing.assert_array_equal(s2.numpy(), whole[1])
    for ranges, threads in [([(0, 5), (5, 29), (29, n)], 1), ([(0, 17), (17, n)], 2), ([(0, 1), (1, n)], 2)]:
        for a, b in zip(whole, sums(ranges, threads), strict=True):
            np.testing.assert_array_equal(a, b)
    s1, s2 = wp.zeros(n, dtype=wp.float64), wp.zeros(n, dtype=wp.float64)
    tracer.accumulate(0, 6, 0, n, s1, s2)
    tracer.accumulate(6, 10, 0, n, s1, s2)  # batches continue the same sample sequence
    np.testing.assert_allclose(s1.numpy(), whole[0], rtol=1e-12)
    other = IndirectTracer(ds, bounces=4, seed=10)
    s1, s2 = wp.zeros(n, dtype=wp.float64), wp.zeros(n, dtype=wp.float64)
    other.accumulate(0, 16, 0, n, s1, s2)
    inside_cupboard = whole[0] == 0.0  # two points lie inside the closed cupboard: no light, whatever the seed
    assert inside_cupboard.sum() == 2
    assert not np.any((s1.numpy() == whole[0]) & ~inside_cupboard)


def test_reuse_tiles_partition_each_surface_compactly() -> None:
    scene = _office()
    offsets = np.array([0, 30, 48])
    points = np.concatenate([scene.surfaces[0].points, scene.surfaces[0].points[:18] + 5.0])
    bounds, members = reuse_tiles(points, offsets, 8)
    assert sorted(members.tolist()) == list(range(48))
    tiles = [members[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    assert all(1 <= len(t) <= 8 for t in tiles)
    assert all((t < 30).all() or (t >= 30).all() for t in tiles)  # never across surfaces
    spread = max(np.ptp(points[t], axis=0).max() for t in tiles)
    assert spread < 2.5  # compact: the 8 × 6 grid spans 5.8 × 3.8 m, a tile at most ~¼ of it


def test_surface_stderr_bounds_correlated_tiles() -> None:
    """Fully correlated points of a tile: their errors add; independent tiles add in quadrature."""
    bounds, members = np.array([0, 2, 4]), np.array([0, 1, 2, 3])
    stderr = np.array([1.0, 1.0, 2.0, 2.0])
    assert surface_stderr(stderr, bounds, members, slice(0, 4)) == pytest.approx(np.sqrt(2.0**2 + 4.0**2) / 4)
    assert surface_stderr(stderr, bounds, members, slice(2, 4)) == pytest.approx(4.0 / 2)


def test_path_reuse_across_an_occluder_matches_plain_paths() -> None:
    """A vertical grid crosses a thin lit shelf: tiles hold points above and below it, whose connections to
    the other points' first vertices cross the shelf or reach its other side. Reuse must agree with plain
    paths (tile size 1) point by point; skipping the connection's shadow ray or its side test puts light
    under the shelf (measured: +120 % and +160 %, z ≈ 12–14)."""
    b = SceneBuilder().add_room((4.0, 3.0, 4.0), floor=0.6, walls=0.6, ceiling=0.6)
    b.add_quad((0.0, 1.0, 4.0), (2.5, 1.0, 4.0), (0.0, 1.0, 0.0), 0.8, name="shelf")
    b.add_point_light("lamp", (3.0, 2.5, 2.0), 1000.0)
    b.add_rect_grid("kido_rect_wall_probe", (1.5, 0.6, 3.0), (1.5, 1.4, 3.0), (1.5, 0.6, 1.0), (8, 8))
    ds = DeviceScene.from_scene(b.build(), device="cpu", bounces=6)
    reuse, reuse_err, _ = run_indirect(ds, samples=512, bounces=6, seed=1)
    plain, plain_err, _ = run_indirect(ds, samples=2048, bounces=6, seed=2, options=TraceOptions(tile_size=1))
    z = (reuse - plain) / np.hypot(reuse_err, plain_err)
    assert np.sqrt(np.mean(z**2)) < 1.4 and np.abs(z).max() < Z_MAX, z


# Record + evaluate: same paths, differentiable


def _convex_room(kind: str = "point") -> Scene:
    """An empty room (convex: visibility is fixed) with one luminaire and two measuring grids."""
    b = SceneBuilder().add_room((5.0, 3.0, 4.0), floor=(0.3, 0.4, 0.5), walls=0.7, ceiling=(0.8, 0.8, 0.7))
    if kind == "point":
        b.add_point_light("lamp", (2.0, 2.5, 1.5), 800.0)
    else:
        b.add_spot_light("lamp", (2.0, 2.5, 1.5), 800.0, outer_cone_rad=1.2)  # inner 0: falloff C¹, no kink
    b.add_rect_grid("kido_rect_workspace_plane", (0.2, 0.8, 3.8), (4.8, 0.8, 3.8), (0.2, 0.8, 0.2), (7, 5))
    b.add_cyl_grid("kido_cyl_activity_person", (3.5, 0.0, 2.5), 1.8, 0.25, (6, 2))
    return b.build()


@pytest.mark.parametrize("device", DEVICES)
def test_record_evaluate_equals_fused(device: str) -> None:
    """PathCache.evaluate and the tracer (fused on the CPU, per path on CUDA) use the same random numbers: same
    means to float32 rounding, also in a scene that occludes (desks) and is coloured (three channels)."""
    for scene in (_convex_room(), _office()):
        ds = DeviceScene.from_scene(scene, device=device, bounces=6)
        fused, _, _ = run_indirect(ds, samples=24, bounces=6, seed=5)
        cache = PathCache(ds, bounces=6, seed=5, samples=24)
        out = wp.zeros(ds.point_count, dtype=float, device=device)
        cache.evaluate(out)
        np.testing.assert_allclose(out.numpy(), fused, rtol=FLOAT32_RTOL, atol=FLOAT32_RTOL * fused.max())
        assert cache.vertex_count > ds.point_count * 24  # more than one vertex per path on average
        assert cache.nbytes >= cache.vertex_count * 40


def test_moved_luminaire_reevaluates_without_retracing() -> None:
    ds = DeviceScene.from_scene(_office(), device="cpu", bounces=4)
    cache = PathCache(ds, bounces=4, seed=2, samples=16)
    ds.update_luminaire(0, position=(1.0, 2.6, 1.0), dimming=0.5)
    moved = wp.zeros(ds.point_count, dtype=float)
    cache.evaluate(moved)
    fresh, _, _ = run_indirect(ds, samples=16, bounces=4, seed=2)
    np.testing.assert_allclose(moved.numpy(), fresh, rtol=FLOAT32_RTOL, atol=FLOAT32_RTOL * fresh.max())


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("kind", ["point", "spot"])
def test_tape_gradient_matches_finite_differences(kind: str, device: str) -> None:
    """d(mean indirect E)/d(luminaire position, rotation, scale) by a Tape over PathCache.evaluate against
    central differences on the same fixed paths (convex room: no visibility changes)."""
    ds = DeviceScene.from_scene(_convex_room(kind), device=device, bounces=4, requires_grad=True)
    cache = PathCache(ds, bounces=4, seed=3, samples=8)
    lum = ds.luminaires
    n = ds.point_count

    def objective() -> float:
        out = wp.zeros(n, dtype=float, device=device)
        cache.evaluate(out)
        return float(out.numpy().astype(np.float64).mean())

    out = wp.zeros(n, dtype=float, device=device, requires_grad=True)
    tape = wp.Tape()
    with tape:
        cache.evaluate(out)
    tape.backward(grads={out: wp.full(n, 1.0 / n, dtype=float, device=device)})
    grads = {"pos": lum.pos.grad.numpy()[0], "rot": lum.rot.grad.numpy()[0], "scale": lum.scale.grad.numpy()[:1]}
    if kind == "point":  # isotropic: E does not depend on the orientation at all
        np.testing.assert_array_equal(grads.pop("rot"), 0.0)
    # E is linear in the scale (a large step is exact) and smooth in position and rotation (O(h²) truncation);
    # the steps keep the float32 rounding of the objective (~1e-7 relative) far below FD_RTOL. CUDA adds the
    # atomics' summation order: repeated evaluations differ by a few float32 ulps (on the CPU they are equal),
    # which moves a central difference by up to spread / 2h; the bound below allows twice the measured spread.
    spread = max(abs(objective() - objective()) for _ in range(3))
    assert spread <= 1e-5 * abs(objective())  # rounding only: a race would scatter far more
    FD_STEP = {"pos": 1e-2, "rot": 1e-3, "scale": 0.1 * float(lum.scale.numpy()[0])}  # m, quaternion units, cd
    FD_RTOL = 2e-3
    for name, grad in grads.items():
        array = getattr(lum, name)
        base = array.numpy().copy()
        flat = base.reshape(-1)
        width = base.shape[1] if base.ndim > 1 else 1
        for c in range(width):
            values = []
            for sign in (1, -1):
                moved = flat.copy()
                moved[c] += sign * FD_STEP[name]
                array.assign(moved.reshape(base.shape))
                values.append(objective())
            array.assign(base)
            fd = (values[0] - values[1]) / (2 * FD_STEP[name])
            scale = max(np.abs(grad).max(), 1e-12)
            assert abs(grad[c] - fd) < FD_RTOL * scale + spread / FD_STEP[name] + 1e-6, (name, c, grad, fd)
    assert np.abs(grads["pos"]).max() > 0 and grads["scale"][0] > 0


def _lit_office(scene: str) -> Scene:
    """Occluding scenes for the recorded shadow rays: the desk office ("office"), the same with nine point
    lights and a sun that the closed room blocks (light selection with a directional slot: "selection"), and the
    cut-out screen of tests/kernels/test_cutouts.py ("cutouts")."""
    if scene == "cutouts":
        from test_cutouts import STRIPES, _floor_under_points
        return _floor_under_points(None, STRIPES, screen=True)
    if scene == "office":
        return _office()
    b = SceneBuilder().add_room((6.0, 3.0, 4.0), floor=(0.2, 0.3, 0.4), walls=0.6, ceiling=0.8)
    b.add_box((1.0, 0.72, 1.0), (3.0, 0.75, 2.0), 0.5, name="desk")
    for k, (x, z) in enumerate([(x, z) for x in (1.0, 3.0, 5.0) for z in (0.8, 2.0, 3.2)]):
        b.add_point_light(f"lamp{k}", (x, 2.8, z), 300.0 + 40.0 * k)
    b.add_directional_light("sun", (0.3, -1.0, 0.2), 1000.0)
    b.add_rect_grid("kido_rect_workspace_plane", (0.1, 0.8, 3.9), (5.9, 0.8, 3.9), (0.1, 0.8, 0.1), (8, 6))
    return b.build()


@pytest.mark.parametrize("scene", ["office", "selection", "cutouts"])
def test_recorded_visibility_gives_the_traced_values_and_gradients(scene: str) -> None:
    """PathCache.evaluate with ``seen`` and ``tape`` (the shadow rays traced once by a launch outside the Tape,
    their answers read by the launch recorded on it) gives bitwise the traced light and Tape gradients, with
    light selection (directional slots) and through cut-outs; the answers include shadowed and lit pairs, so
    reading them wrongly would show."""
    ds = DeviceScene.from_scene(_lit_office(scene), device="cpu", bounces=4, requires_grad=True)
    assert ds.features.occlusion and ds.features.light_selection is (scene == "selection")
    assert ds.features.cutouts is (scene == "cutouts") and ds.features.has_directional is (scene == "selection")
    cache = PathCache(ds, bounces=4, seed=3, samples=8)
    n, lum, slots = ds.point_count, ds.luminaires, cache.visibility_slots()
    assert slots == (2 if scene == "selection" else 1)
    seen = wp.full(cache.vertex_count * slots, 2, dtype=wp.uint8)  # 2: a slot without a luminaire, unwritten
    results = []
    for answers in (None, seen):
        out = wp.zeros(n, dtype=float, requires_grad=True)
        tape = wp.Tape()
        if answers is None:
            with tape:
                cache.evaluate(out)
        else:
            cache.evaluate(out, seen=answers, tape=tape)
        assert len(tape.launches) == 1
        tape.backward(grads={out: wp.full(n, 1.0 / n, dtype=float)})
        results.append([out.numpy().copy()] + [getattr(lum, name).grad.numpy().copy() for name in ("pos", "rot",
                                                                                                     "scale")])
        tape.zero()
    flags = seen.numpy()
    assert np.count_nonzero(flags == 0) > 0 and np.count_nonzero(flags == 1) > 0 and set(np.unique(flags)) <= {0, 1, 2}
    assert np.abs(results[0][0]).max() > 0 and np.abs(results[0][1]).max() > 0
    for traced, read in zip(*results, strict=True):
        np.testing.assert_array_equal(read, traced)
    with pytest.raises(ValueError, match="entries"):
        cache.evaluate(wp.zeros(n, dtype=float), seen=seen[:1], tape=wp.Tape())
    with pytest.raises(ValueError, match="together"):
        cache.evaluate(wp.zeros(n, dtype=float), seen=seen)
