"""The catalogue search's warm start: the best regular grid's dimming rule (E linear in dimming), the optimiser
from that grid (never worse than its start, the grid kept when the optimised layout fails), and the cost
objective."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from test_catalogue import FAST, TASK, room, write_product

from kido_warp.errors import KidoError
from kido_warp.evaluation.checks import AVERAGE
from kido_warp.evaluation.evaluation import evaluate
from kido_warp.evaluation.verdict import COVERAGE_K
from kido_warp.optimize import search
from kido_warp.optimize.catalogue import load_catalogue
from kido_warp.optimize.grids import best_grids, grid_scene
from kido_warp.optimize.search import search_catalogue
from kido_warp.optimize.solve import coarsened
from kido_warp.optimize.verify import verify_layout
from kido_warp.simulation import Simulation


@pytest.fixture
def products(tmp_path: Path):
    """small (785 lm, 10 W, price 10) and big (3,140 lm, 45 W, price 5), as a TOML catalogue."""
    write_product(tmp_path, "small", 0.5, 10.0)
    write_product(tmp_path, "big", 2.0, 45.0)
    toml = tmp_path / "catalogue.toml"
    toml.write_text('[[product]]\nfile = "small.ies"\nprice = 10\n\n[[product]]\nfile = "big.ies"\nprice = 5\n')
    return load_catalogue(toml)


def test_a_grids_dimming_puts_the_tightest_average_on_its_limit_at_two_sigma(products) -> None:
    """Independent check of the rule the grids rest on: a run of the grid at the estimated dimming, same seed and
    paths, has its tightest average's value − 2σ exactly on the limit (E and σ both scale with the dimming)."""
    small = products[0]
    found = best_grids(room(), small, requirements=TASK, device="cpu", resolution=(6, 6), seed=3)
    grid = found.best[0]
    assert found.estimated >= 1 and 0 < grid.dimming < 1
    assert grid.power_W == pytest.approx(grid.count * 10 * grid.dimming)
    model = grid_scene(coarsened(room(), (6, 6)), small, grid.nx, grid.nz, grid.dimming)
    result = Simulation(model, device="cpu", seed=3).run(samples=32)
    checks = [c for s in evaluate(model, result, TASK).surfaces for c in s.checks
              if c.required and c.limit and c.rule.metric == AVERAGE]
    assert min((c.value - COVERAGE_K * c.stderr) / c.limit for c in checks) == pytest.approx(1.0, rel=1e-4)


def test_the_optimiser_from_the_best_grid_uses_no_more_power_than_its_start(products) -> None:
    grids = []
    result = search_catalogue(room(), None, products, objective="power", counts=(2, 4),
                              on_grids=lambda p, g: grids.append((p.name, g)), **FAST)
    assert [name for name, _ in grids] == ["small", "big"]  # every product's grids first, in catalogue order
    trial = result.trial
    assert trial.compliant and result.solution.verification.verdict == "pass"
    assert trial.start.startswith("regular grid") and trial.layout.startswith("optimised")
    start_dimming = float(trial.start.rpartition("dimming ")[2])
    assert trial.power_W <= trial.installed_W * start_dimming  # the grid is a feasible start: only improved on
    assert trial.power_W == pytest.approx(result.product.watts * result.solution.layout.dimming[:trial.count].sum())


def test_the_grid_is_kept_when_the_optimised_layout_fails(products, monkeypatch) -> None:
    """An optimiser whose layout fails the verification (dimmed to 30 %): the answer is the verified grid."""
    real = search._Search._optimise

    def failing(self, start, product, count):
        solution = real(self, start, product, count)
        layout = replace(solution.layout, dimming=solution.layout.dimming * 0.3)
        scene = layout.applied_to(solution.scene)
        return replace(solution, layout=layout, scene=scene, verification=verify_layout(
            scene, None, TASK, samples=FAST["verify_samples"], device="cpu"))

    monkeypatch.setattr(search._Search, "_optimise", failing)
    tried = []
    result = search_catalogue(room(), None, products[:1], objective="power", counts=(4, 4),
                              on_trial=lambda p, t: tried.append(t), **FAST)
    assert not tried[0].compliant and "missed" not in tried[0].reason  # the optimised layout, failed verified
    trial = result.trial
    assert trial.compliant and trial.layout.startswith("regular grid") and result.solution.stats["kept_start"]
    positions = result.solution.layout.position[:4]
    grid = grid_scene(room(), products[0], 4, 1)
    np.testing.assert_allclose(positions, [lum.position for lum in grid.luminaires[:4]])  # the grid itself


def test_cost_picks_the_lowest_installed_price_then_power(products) -> None:
    result = search_catalogue(room(), None, products, objective="cost", counts=(2, 4), **FAST)
    # big: 2 × 5 = 10 (its two luminaires light the desk); small needs 4 × 10 = 40: far dearer, not optimised
    assert result.product.name == "big" and result.trial.price == pytest.approx(result.count * 5.0)
    small = next(r for r in result.products if r.product.name == "small")
    assert small.trials == [] and "not optimised" in small.note
    assert result.solution.verification.verdict == "pass"


def test_cost_tries_fewer_luminaires_while_they_comply(products, monkeypatch) -> None:
    """After the grid's answer (5 luminaires), cost goes down one count at a time and stops at the first failure."""
    from kido_warp.optimize.grids import Grid, GridSearch
    from kido_warp.optimize.search import Trial

    tried = []

    def trial(count: int) -> Trial:
        tried.append(count)
        ok = count >= 3
        return Trial(count, ok, None if ok else "too dark", count * 10.0, count * 9.0, 0.0, price=count * 10.0)

    monkeypatch.setattr(search._Search, "grids", lambda self, p, span: GridSearch(
        [Grid(p.name, 5, 1, 0.5, 50.0, dimming=0.9)], 1, 1, 0))
    monkeypatch.setattr(search._Search, "from_grid", lambda self, p, grid: trial(grid.count))
    monkeypatch.setattr(search._Search, "count_trial", lambda self, p, n: trial(n))
    result = search_catalogue(room(), None, products[:1], objective="cost", counts=(1, 8), **FAST)
    assert tried == [5, 4, 3, 2] and result.count == 3 and result.trial.price == 30.0


def test_cost_needs_every_products_price(products) -> None:
    unpriced = [replace(products[0], price=None), products[1]]
    with pytest.raises(KidoError, match=r"--objective cost needs every product's price: small states none \(give "
                                        r"price in a TOML catalogue\)"):
        search_catalogue(room(), None, unpriced, objective="cost", **FAST)
