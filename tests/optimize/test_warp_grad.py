"""The illuminance model's Tape gradients (direct + indirect, paths fixed) against central finite differences
with the same recorded paths, for every parameter kind, and its values against the forward simulation."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import DEVICES
from optimize_scenes import convex_room

from kido_warp.optimize.params import Layout
from kido_warp.optimize.warp_grad import IlluminanceModel
from kido_warp.simulation import Simulation

SAMPLES = 4
"""Recorded paths per point: the gradient is checked for the fixed paths, so their number only sets the cost."""
BOUNCES = 3
FD_STEP = {"position": 3e-3, "rotation": 1e-3, "dimming": 0.05}
"""Central-difference steps [m, quaternion units, 1]: E is linear in the dimming (any step is exact) and
smooth in pose for a KHR spot (O(h²) truncation ≈ 1e-5 relative); float32 rounding of Σ cᵢEᵢ (≈ 1e-7 of it)
divided by 2h stays below 1e-4 of the gradient."""
FD_RTOL = {"spot": 5e-4, "photometric": 1e-2}
"""Relative to the largest gradient entry. Spot: truncation and rounding only. Tabulated (5° cells): the
bilinear table is C⁰, points whose direction crosses a node within ±h see a one-sided slope in the difference
(docs/design.md, Warp: C0 table), a percent-level effect on a sum over few points (measured: spot 7e-5, table 7e-3)."""
FLOAT32_RTOL = 2e-5
"""The model and the simulation sum the same float32 terms in different orders (atomics vs per-sample sums)."""


def _fd_check(model: IlluminanceModel, layout: Layout, cotangent: np.ndarray, rtol: float) -> None:
    inputs = (layout.position, layout.rotation, layout.dimming)
    grads = model.vjp(inputs, cotangent)
    for k, (name, grad) in enumerate(zip(("position", "rotation", "dimming"), grads, strict=True)):
        h = FD_STEP[name]
        fd = np.zeros_like(grad)
        for index in np.ndindex(grad.shape):
            values = []
            for sign in (1.0, -1.0):
                moved = [a.copy() for a in inputs]
                moved[k][index] += sign * h
                values.append(float(cotangent @ model.forward(*moved)))
            fd[index] = (values[0] - values[1]) / (2 * h)
        scale = np.abs(fd).max()
        assert scale > 0, name
        np.testing.assert_allclose(grad, fd, rtol=0, atol=rtol * scale, err_msg=name)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize(("kind", "coloured"), [("spot", False), ("spot", True), ("photometric", False)])
def test_tape_gradients_match_central_differences(kind: str, coloured: bool, device: str) -> None:
    """d(c·E)/d(position, rotation, dimming) of both luminaires: direct + indirect (indirect is the coloured
    room's spectral channels), convex room (visibility never changes), same recorded paths on both sides."""
    scene = convex_room(kind, coloured=coloured, dimming=0.7)
    model = IlluminanceModel(scene, bounces=BOUNCES, samples=SAMPLES, seed=1, device=device)
    assert model.device_scene.features.indirect and model.device_scene.features.spectral is coloured
    cotangent = np.random.default_rng(2).uniform(0.5, 1.5, model.point_count)
    _fd_check(model, Layout.of(scene), cotangent, FD_RTOL[kind])


def test_indirect_part_of_the_gradient_is_checked() -> None:
    """On the wall grid the interreflected light's share of the position gradient (about 16 %) is far above the
    check's tolerance (5e-4): the check above would fail if the indirect gradient were missing."""
    scene = convex_room("spot")
    layout = Layout.of(scene)
    direct_only = IlluminanceModel(scene, bounces=0, device="cpu")
    full = IlluminanceModel(scene, bounces=BOUNCES, samples=SAMPLES, seed=1, device="cpu")
    wall = np.zeros(full.point_count)
    wall[scene.surface_offsets()[1]:] = 1.0
    inputs = (layout.position, layout.rotation, layout.dimming)
    g_direct, g_full = direct_only.vjp(inputs, wall)[0], full.vjp(inputs, wall)[0]
    assert np.abs(g_full - g_direct).max() > 0.1 * np.abs(g_full).max()


@pytest.mark.parametrize("device", DEVICES)
def test_values_equal_the_forward_simulation(device: str) -> None:
    """Same seed and samples: the recorded paths are the simulation's (direct exact, indirect the same mean)."""
    scene = convex_room("photometric", coloured=True)
    model = IlluminanceModel(scene, bounces=BOUNCES, samples=SAMPLES, seed=4, device=device)
    layout = Layout.of(scene)
    E = model.forward(layout.position, layout.rotation, layout.dimming)
    reference = Simulation(scene, bounces=BOUNCES, seed=4, device=device).run(samples=SAMPLES).E_lux
    np.testing.assert_allclose(E, reference, rtol=FLOAT32_RTOL, atol=FLOAT32_RTOL * reference.max())


def test_a_moved_layout_is_evaluated_anew_and_revisits_are_exact() -> None:
    scene = convex_room("spot")
    model = IlluminanceModel(scene, bounces=BOUNCES, samples=SAMPLES, seed=1, device="cpu")
    layout = Layout.of(scene)
    first = model.forward(layout.position, layout.rotation, layout.dimming)
    moved = Layout(layout.position + (0.5, 0.0, -0.3), layout.rotation, layout.dimming)
    other = model.forward(moved.position, moved.rotation, moved.dimming)
    moved_scene = moved.applied_to(scene)
    reference = Simulation(moved_scene, bounces=BOUNCES, seed=1, device="cpu").run(samples=SAMPLES).E_lux
    np.testing.assert_allclose(other, reference, rtol=FLOAT32_RTOL, atol=FLOAT32_RTOL * reference.max())
    assert np.abs(other - first).max() > 1.0
    np.testing.assert_array_equal(model.forward(layout.position, layout.rotation, layout.dimming), first)


CHUNK_RTOL = 1e-5
"""Chunked and one-launch results sum the same float32 terms in other orders (per chunk, then across chunks)."""


@pytest.mark.parametrize("luminaires", [2, 9])
def test_chunked_values_and_gradients_equal_the_one_launch_ones(luminaires: int) -> None:
    """Points and recorded vertices split over 2 or 3 concurrent chunks (each its own indirect sum and gradient
    arrays) give the one-launch E and VJP; with 9 luminaires (light selection at the vertices) too. A shared
    gradient array would lose updates to the race (docs/design.md, Warp: CPU atomics), a missed chunk its share."""
    rng = np.random.default_rng(3)
    positions = None if luminaires == 2 else [(x, 2.6, z) for x in (0.8, 2.0, 3.2) for z in (0.9, 2.0, 3.1)]
    scene = convex_room("photometric", positions=positions, dimming=0.6)
    layout = Layout.of(scene)
    inputs = (layout.position, layout.rotation, layout.dimming)
    one = IlluminanceModel(scene, bounces=BOUNCES, samples=SAMPLES, seed=1, device="cpu", chunks=1)
    assert one.device_scene.features.light_selection is (luminaires >= 8)
    cotangent = rng.uniform(0.5, 1.5, one.point_count)
    E1, g1 = one.forward(*inputs), one.vjp(inputs, cotangent)
    for chunks in (2, 3):
        model = IlluminanceModel(scene, bounces=BOUNCES, samples=SAMPLES, seed=1, device="cpu", chunks=chunks)
        assert model.chunks == chunks
        np.testing.assert_allclose(model.forward(*inputs), E1, rtol=0, atol=CHUNK_RTOL * E1.max())
        for _ in range(2):  # twice: the gradient arrays are zeroed between calls
            grads = model.vjp(inputs, cotangent)
            for name, g, reference in zip(("position", "rotation", "dimming"), grads, g1, strict=True):
                np.testing.assert_allclose(g, reference, rtol=0, atol=CHUNK_RTOL * np.abs(reference).max(),
                                           err_msg=f"{name}, {chunks} chunks")


def test_recorded_shadow_rays_give_the_traced_values_and_gradients() -> None:
    """The office (desks and partitions occlude): the model that records the paths' shadow rays once per
    forward evaluation (outside the Tape) gives bitwise the E and VJP of the one that traces them inside it, in
    2 chunks, at two layouts (the answers are recorded anew for a moved layout)."""
    from optimize_office import office

    from kido_warp.optimize import coarsened

    scene = coarsened(office(3), (4, 4))
    models = [IlluminanceModel(scene, bounces=BOUNCES, samples=2, seed=1, device="cpu", chunks=2,
                               visibility_bytes=cap) for cap in (0, 1 << 28)]
    assert models[0].visibility_nbytes == 0 and models[1].visibility_nbytes > 0
    layout = Layout.of(scene)
    cotangent = np.random.default_rng(5).uniform(0.5, 1.5, models[0].point_count)
    for shift in (0.0, 0.4):
        inputs = (layout.position + (shift, 0.0, -shift), layout.rotation, layout.dimming)
        traced, recorded = (m.forward(*inputs) for m in models)
        np.testing.assert_array_equal(recorded, traced)
        for g_recorded, g_traced in zip(models[1].vjp(inputs, cotangent), models[0].vjp(inputs, cotangent),
                                        strict=True):
            np.testing.assert_array_equal(g_recorded, g_traced)
    flags = models[1]._seen.numpy()
    assert 0 < np.count_nonzero(flags == 0) < len(flags)  # shadowed and lit pairs: a wrong read would show
