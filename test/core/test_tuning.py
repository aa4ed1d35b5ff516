"""Gain tuning of Section VI-A."""
from test.core.scenarios import shipped

import numpy as np
from platoon_ros.core.tuning import beta_grid, golden_section, grid_edge, stage_cost, tune
import pytest


def test_stage_costs():
    z, zv, ul = np.array([10.0]), np.array([2.0]), np.array([3.0])
    assert stage_cost('g1', z, zv, ul)[0] == 13.0
    assert stage_cost('g2', z, zv, ul)[0] == 23.0
    assert stage_cost('g3', -z, zv, ul)[0] == 16.0
    with pytest.raises(ValueError, match='cost'):
        stage_cost('g4', z, zv, ul)


def test_grid_starts_at_alpha():
    grid = beta_grid(shipped('paper_baseline'), 10, 200.0)
    assert grid[0] == pytest.approx(55.56) and grid[-1] == 200.0 and len(grid) == 10
    with pytest.raises(ValueError, match='beta_max'):
        beta_grid(shipped('paper_baseline'), 10, 50.0)


def test_golden_section_finds_a_minimum():
    x, fx, evaluations = golden_section(lambda b: (b - 88.0) ** 2, 55.0, 200.0, 0.01)
    assert x == pytest.approx(88.0, abs=0.01) and len(evaluations) < 30


def test_tune_reports_the_best_of_the_table_with_horizon_and_leader():
    report = tune(shipped('paper_baseline', duration_s=20.0), 'g1', points=4, beta_max=200.0,
                  refine=True, tolerance=5.0)
    costs = [e['cost'] for e in report['grid']]
    assert report['best_cost'] <= min(costs)
    assert report['horizon_s'] == 20.0 and report['leader'] == 'pulses'
    assert report['refined'] and all(np.isfinite(e['cost']) for e in report['refined'])
    # g1 penalises velocity disagreement and effort: the paper finds larger beta better.
    assert costs[-1] < costs[0]


def test_an_optimum_at_an_end_of_the_grid_is_said():
    assert grid_edge(55.6, 55.56, 200.0, 0.5) == 'alpha'
    assert grid_edge(199.7, 55.56, 200.0, 0.5) == 'beta_max'
    assert grid_edge(120.0, 55.56, 200.0, 0.5) is None
    # over 5 s g2 is lowest at the grid's upper end (over 100 s at alpha: docs/experiments.md)
    report = tune(shipped('paper_baseline', duration_s=5.0), 'g2', points=3)
    assert report['best_beta'] == 200.0 and report['grid_edge'] == 'beta_max'
