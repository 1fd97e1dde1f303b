# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Optimising the office layout: optimistix through JAX, and PyTorch
#
# All three comets of the bundled office start in one corner. The problem is a residual function
# r(θ) (`LayoutProblem`): θ ↦ a feasible layout (positions on the ceiling plane inside the room) ↦ the
# illuminance on the measuring points (Warp, fixed recorded paths) ↦ the relative shortfalls of EN 12464-1
# task 34.2. Its vector-Jacobian product is one Warp Tape backward pass, so any reverse-mode framework can
# drive it:
#
# * JAX: `jax_function(problem)` is a `jax.custom_vjp` over `jax.pure_callback`s: jittable, and optimistix
#   minimisers (BFGS) or least-squares solvers (Levenberg–Marquardt, with `options={"jac": "bwd"}`) use it;
# * PyTorch: `torch_function(problem)` is a `torch.autograd.Function`, for torch optimisers (Adam here).
#
# The verdict always comes from a fresh simulation (`verify_layout`), never from the optimiser's estimate.
# Set `QUICK=1` for a smoke run (the test suite does).

# %%
import os
import tempfile
import time
from pathlib import Path

# A notebook uses the optional frameworks directly; the project-wide ban on module-level imports of them
# (TID253) keeps the library cheap to import and does not apply here.
import jax.numpy as jnp  # noqa: TID253
import matplotlib.pyplot as plt
import numpy as np
import optimistix as optx  # noqa: TID253
import torch  # noqa: TID253

from kido_warp.errors import KidoError
from kido_warp.optimize import (
    IlluminanceModel,
    LayoutProblem,
    LayoutSpace,
    Objective,
    jax_function,
    optimise,
    torch_function,
    verify_layout,
)
from kido_warp.optimize.catalogue import load_catalogue
from kido_warp.optimize.search import search_catalogue
from kido_warp.optimize.solve import ATOL, RTOL
from kido_warp.scene.gltf import load_scene
from kido_warp.scenes import SCENES_DIR, scene_path

QUICK = os.environ.get("QUICK") == "1"
GRID = (6, 6) if QUICK else (16, 16)
VERIFY_GRID = (6, 6) if QUICK else (32, 32)
SAMPLES, VERIFY_SAMPLES = (2, 8) if QUICK else (8, 256)
STEPS = 4 if QUICK else 150

office = load_scene(scene_path("office"), resolution_override=VERIFY_GRID)
start = LayoutSpace(office, ("position",)).corner_layout(0.5).applied_to(office)  # all three in one corner
coarse = load_scene(scene_path("office"), resolution_override=GRID)
coarse = LayoutSpace(coarse, ("position",)).corner_layout(0.5).applied_to(coarse)
space = LayoutSpace(coarse, ("position",))
model = IlluminanceModel(coarse, bounces=32, samples=SAMPLES, seed=0, device="cpu")
objective = Objective(coarse, "34.2", spacing_pairs=space.pairs, min_spacing=space.min_spacing)
problem = LayoutProblem(space, model, objective)
theta0 = space.theta(space.reference)
print(f"θ has {problem.size} entries ({', '.join(space.labels)}); {problem.output_size} residuals; "
      f"J(start) = {problem.loss(theta0):.4f}")

# %% [markdown]
# ## optimistix BFGS on J = ½‖r‖²
#
# float32 on the JAX side, so a relative tolerance of 1e-3; J is small near compliance (a 1 % shortfall
# is 5e-5), so the absolute tolerance is far smaller.

# %%
residuals = jax_function(problem)


def loss(theta, args):
    r = residuals(theta)
    return 0.5 * jnp.sum(r * r)


begin = time.perf_counter()
bfgs = optx.minimise(loss, optx.BFGS(rtol=RTOL, atol=ATOL), jnp.asarray(theta0, jnp.float32), max_steps=STEPS,
                     throw=False)
bfgs_s = time.perf_counter() - begin
theta_bfgs = np.asarray(bfgs.value, dtype=np.float64)
print(f"BFGS: {int(bfgs.stats['num_steps'])} steps, J = {problem.loss(theta_bfgs):.6f}, {bfgs_s:.1f} s, "
      f"result: {optx.RESULTS[bfgs.result] or 'successful'}")

# %% [markdown]
# ## optimistix Levenberg–Marquardt on r
#
# The Jacobian comes from reverse mode (`jac="bwd"`): one VJP per residual, vmapped sequentially through the
# callback (the default forward mode cannot go through a custom VJP). Fewer, dearer steps.

# %%
begin = time.perf_counter()
lm = optx.least_squares(lambda theta, args: residuals(theta), optx.LevenbergMarquardt(rtol=RTOL, atol=ATOL),
                        jnp.asarray(theta0, jnp.float32), options={"jac": "bwd"}, max_steps=max(STEPS // 10, 2),
                        throw=False)
lm_s = time.perf_counter() - begin
theta_lm = np.asarray(lm.value, dtype=np.float64)
print(f"LM: {int(lm.stats['num_steps'])} steps, J = {problem.loss(theta_lm):.6f}, {lm_s:.1f} s")

# %% [markdown]
# ## PyTorch Adam on the same problem

# %%
theta = torch.tensor(theta0, dtype=torch.float64, requires_grad=True)
adam = torch.optim.Adam([theta], lr=0.3)  # θ spans about π per coordinate (the sine map): steps of 0.3
r_fn = torch_function(problem)
torch_history = []
begin = time.perf_counter()
for _ in range(STEPS):
    adam.zero_grad()
    r = r_fn(theta)
    J = 0.5 * torch.sum(r * r)
    J.backward()
    adam.step()
    torch_history.append(float(J.detach()))
torch_s = time.perf_counter() - begin
theta_adam = theta.detach().numpy()
print(f"Adam: {STEPS} steps, J = {problem.loss(theta_adam):.6f}, {torch_s:.1f} s")

# %% [markdown]
# ## The high-level call, and the verdicts from fresh simulations
#
# `optimise` wraps the above (multi-start, progress, the spacing projection, verification on the scene's own
# grid with a new seed). One start here: the clustered layout.

# %%
solution = optimise(start, "34.2", starts=1, max_steps=STEPS, throw=False, resolution=GRID, samples=SAMPLES,
                    verify_samples=VERIFY_SAMPLES)
before = verify_layout(start, "34.2", samples=VERIFY_SAMPLES)
after = solution.verification
print(f"desks: {before.workspace_verdict} → {after.workspace_verdict}; room: {before.verdict} → "
      f"{after.verdict}; {solution.stats['steps']} steps, {solution.stats['time_s']:.1f} s")
for b, a in zip(before.evaluation.surfaces[:4], after.evaluation.surfaces[:4], strict=True):
    print(f"  {b.surface.name:28} Ē {b.metrics.E_avg:6.1f} → {a.metrics.E_avg:6.1f} lx   "
          f"U_o {b.metrics.U_o:.2f} → {a.metrics.U_o:.2f}")

figure, (ax_history, ax_plan) = plt.subplots(1, 2, figsize=(11, 4))
ax_history.semilogy(solution.history, label="optimise (BFGS)")
ax_history.semilogy(torch_history, label="Adam (torch)")
ax_history.set(xlabel="step", ylabel="objective J")
ax_history.legend()
for s in office.surfaces:
    if s.type == "workspace":
        p = s.points
        ax_plan.add_patch(plt.Rectangle((p[:, 0].min(), p[:, 2].min()), np.ptp(p[:, 0]), np.ptp(p[:, 2]),
                                        fill=False))
ax_plan.plot(*space.reference.position[:, [0, 2]].T, "o", color="grey", label="start")
for label, t, marker in (("BFGS", theta_bfgs, "s"), ("LM", theta_lm, "D"), ("Adam", theta_adam, "^")):
    ax_plan.plot(*space.layout(t).position[:, [0, 2]].T, marker, label=label, alpha=0.7)
ax_plan.plot(*solution.layout.position[:, [0, 2]].T, "r*", markersize=12, label="optimise")
lo, hi = office.bounds()
ax_plan.set(xlim=(lo[0], hi[0]), ylim=(lo[2], hi[2]), xlabel="x [m]", ylabel="z [m]", aspect="equal",
            title="luminaires on the ceiling plane (desks outlined)")
ax_plan.legend(fontsize=7)

# %% [markdown]
# ## Which product, how many: the catalogue search with `--objective power` and `cost`
#
# A planner's question is rather: which product, how many luminaires, where and at what dimming, so that the
# task is met at the lowest installed power (or price)? `search_catalogue` replaces the office's luminaires by
# N of each catalogue product (at the mounting height, the comets' orientation and maintenance factor): first
# the best regular grid of each product by estimate (what a planner lays out by hand: `optimize/grids.py`),
# then the optimiser from that grid (the warm start) for positions and dimming (power objective: the energy
# term weighed by wattage, and the exact uniform dimming trim), every answer judged by its fresh verification;
# when no grid can comply, the count search (doubling from the lumen method's count, then bisection). The
# catalogue is a TOML file here: the bundled comet (its file states 314 W) and the bundled Lambertian panel,
# whose file states no wattage, at an assumed 30 W (the TOML's `watts` overrides the file), with prices for
# `objective="cost"` (the lowest installed price, then power).

# %%
folder = Path(tempfile.mkdtemp())
(folder / "catalogue.toml").write_text(
    f'[[product]]\nfile = "{SCENES_DIR / "luminaires" / "comet.ies"}"\nprice = 120\n\n'
    f'[[product]]\nfile = "{SCENES_DIR / "luminaires" / "lambertian_1000cd.ies"}"\nname = "panel"\nwatts = 30\n'
    'price = 45\n')
products = load_catalogue(folder / "catalogue.toml")


def catalogue_search(objective: str) -> tuple[object, str, list, list]:
    """The search for ``objective``: (its CatalogueSolution or None, the failure, the trials, the grid searches)."""
    tried, grids, failure = [], [], ""
    begin = time.perf_counter()
    try:
        found = search_catalogue(office, "34.2", products, objective=objective, device="cpu", resolution=GRID,
                                 samples=SAMPLES, verify_samples=VERIFY_SAMPLES, max_steps=STEPS,
                                 counts=(2, 3) if QUICK else None, on_trial=lambda p, t: tried.append((p.name, t)),
                                 on_grids=lambda p, g: grids.append((p.name, g)))
    except KidoError as error:  # a quick run's few steps may leave every count short: the search says so
        found, failure = None, str(error)
    for name, g in grids:
        print(f"{name}: " + (f"best regular grid {g.best[0].label} at dimming {g.best[0].dimming:.3f}" if g.best else
                             f"no regular grid can comply ({'; '.join(g.failures[:1]) or 'none fits'})"))
    for name, t in tried:
        print(f"{name} × {t.count}: " + (f"complies, {t.power_W:.0f} W in use" if t.compliant else f"fails: {t.reason}")
              + f" ({t.layout}, from the {t.start})")
    if found is not None:
        chosen = found.trial
        print(f"{objective}: {found.count} × {found.product.name}, {chosen.power_W:.0f} W in use of "
              f"{chosen.installed_W:.0f} W installed, price {chosen.price:g} ({time.perf_counter() - begin:.1f} s)")
    else:
        print(f"{objective}: {failure} ({time.perf_counter() - begin:.1f} s)")
    return found, failure, tried, grids


search, failure, tried, grids = catalogue_search("power")
print(f"the office's three comets at 0.3: {3 * 314 * 0.3:.0f} W in use")
cheapest, cheapest_failure, _, _ = catalogue_search("cost")

# %% tags=["test"]
assert [name for name, _ in grids] == [p.name for p in products]  # every product's grids searched
for found, why in ((search, failure), (cheapest, cheapest_failure)):
    if found is None:
        assert QUICK and all(f"{p.name} × " in why for p in products)  # each product's largest count's failure
    else:
        assert found.solution.scene.luminaires[0].photometry is found.product.photometry
        assert found.trial.compliant and found.solution.verification.verdict == "pass"
if cheapest is not None and search is not None:
    assert cheapest.trial.price <= search.trial.price
if not QUICK:
    assert search is not None and cheapest is not None
assert problem.loss(theta_bfgs) < problem.loss(theta0)
assert problem.loss(theta_lm) < problem.loss(theta0)
assert torch_history[-1] < torch_history[0]
assert solution.history[-1] < solution.history[0] and solution.layout.is_finite()
if not QUICK:
    assert after.workspace_verdict == "pass", after.workspace_verdict
