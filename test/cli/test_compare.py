"""
``platoon compare``: every combination runs, the table and JSON say what the laws did.

The runner is pluggable, bad input is one clear line.
"""
import json
from test.core.scenarios import SCENARIO_DIR

import numpy as np
from platoon_ros.cli.main import main
from platoon_ros.core.scenario import read_raw, ScenarioError
from platoon_ros.core.simulator import simulate_sampled
from platoon_ros.graph import compare
import pytest


def test_compare_writes_table_json_and_plots(tmp_path, capsys):
    out = tmp_path / 'cmp'
    assert main([
        'compare', 'compare_car', '--controllers', 'paper,ploeg,path,acc', '--delays', '0,0.2',
        '--leader', 'sinusoid', '--duration', '6', '--vehicles', '4', '--settle', '1', '--out',
        str(out)
    ]) == 0
    rows = json.loads((out / 'comparison.json').read_text())['combinations']
    assert [(r['law'], r['theta_s']) for r in rows] == [
        (law, theta) for law in ('paper', 'ploeg', 'path', 'acc') for theta in (0.0, 0.2)
    ]
    for r in rows:
        assert r['vehicles'] == 4 and r['leader'] == 'sinusoid' and not r['collision']
        assert len(r['string_gain_peak']) == 2 and len(r['spacing_error_max_per_follower_m']) == 3
        # the leader's 1.26 m/s^2 sinusoid reaches everyone
        assert r['control_effort_rms_mps2'] > 0.3
    by = {(r['law'], r['theta_s']): r for r in rows}
    assert by[('paper', 0.0)]['spacing_error_max_m'] < 1e-6 and by[(
        'paper', 0.0)]['string_gain_peak'] == [None, None]
    assert by[('ploeg', 0.0)]['spacing_error_max_m'] < by[('ploeg', 0.2)]['spacing_error_max_m']
    # no communication
    assert by[('acc', 0.0)]['spacing_error_rms_m'] == by[('acc', 0.2)]['spacing_error_rms_m']
    # the theta*v headway
    assert by[('paper', 0.2)]['min_gap_m'] > by[('paper', 0.0)]['min_gap_m'] + 1.9
    assert by[('path', 0.0)]['min_gap_m'] == pytest.approx(5.0, abs=1e-6)
    table = (out / 'comparison.md').read_text()
    assert table.count('\n| ') == 8 + 1 and '| ploeg | 0.2 | no |' in table
    assert all((out / name).stat().st_size > 10_000
               for name in ('spacing_errors.png', 'string_gains.png'))
    assert 'head-to-tail' in capsys.readouterr().out


def test_the_runner_is_a_parameter_and_sees_each_combinations_scenario(tmp_path):
    seen = []

    def runner(scenario):
        seen.append((scenario.controller.law, scenario.theta_s, scenario.actuation_lag_s,
                     scenario.leader.kind))
        return simulate_sampled(scenario, record_every=5)

    combos = compare.combination_scenarios(read_raw(SCENARIO_DIR / 'compare_base.yaml'),
                                           'compare_base.yaml', ['ploeg', 'acc'], [0.0, 0.05],
                                           leader='brake', lag_s=0.1, duration_s=2.0)
    rows, results = compare.run_comparison(combos, runner)
    assert seen == [('ploeg', 0.0, 0.1, 'brake'), ('ploeg', 0.05, 0.1, 'brake'),
                    ('acc', 0.0, 0.1, 'brake'), ('acc', 0.05, 0.1, 'brake')]
    assert len(rows) == 4 and all(len(r.t) == 41 for r in results)
    assert rows[0]['duration_s'] == 2.0 and rows[0]['actuation_lag_s'] == 0.1


def test_the_emergency_brake_stops_every_law_without_a_collision():
    combos = compare.combination_scenarios(read_raw(SCENARIO_DIR / 'compare_base.yaml'),
                                           'compare_base.yaml', ['paper', 'ploeg', 'path', 'acc'],
                                           [0.0], leader='brake', duration_s=50.0)
    rows, results = compare.run_comparison(combos, compare.offline_runner(10))
    for row, result in zip(rows, results):
        assert not row['collision'] and row['min_gap_m'] > 1.0, row['law']
        assert np.all(result.v[-1] < 0.5), row['law']


@pytest.mark.parametrize('argv,words', [
    (['compare', 'compare_base', '--controllers', 'paper,pid'
      ], "--controllers: unknown law 'pid'"),
    (['compare', 'compare_base', '--leader', 'zigzag'
      ], "--leader: compare_base.yaml has no manoeuvre 'zigzag'"),
    (['compare', 'compare_base', '--delays', '0,0.015'
      ], 'theta_s: expected a whole number of control periods'),
    (['compare', 'compare_base', '--delays', 'soon'
      ], '--delays: expected comma-separated numbers'),
    (['compare', 'compare_base', '--lag', '-1'
      ], 'plant.actuation_lag_s: expected a number >= 0.0'),
    (['compare', 'compare_base', '--vehicles', '1'], 'vehicles.count: expected an integer >= 2'),
])
def test_bad_input_exits_2_with_one_clear_line(argv, words, tmp_path, capsys):
    assert main(argv + ['--out', str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert words in err and 'Traceback' not in err and err.count('\n') == 1


def test_a_combination_is_validated_like_a_scenario():
    raw = read_raw(SCENARIO_DIR / 'paper_heterogeneous.yaml')  # per-vehicle lists for 6 vehicles
    with pytest.raises(ScenarioError, match='vehicles.gamma: expected 3 values'):
        compare.combination_scenarios(raw, 'paper_heterogeneous.yaml', ['paper'], [0.0],
                                      vehicles=3)
