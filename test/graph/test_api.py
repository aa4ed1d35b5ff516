"""
The Python API of a run, ``platoon_ros.graph.run``, as README's "A run from Python" shows it.

A lockstep run gives the summary and the controls of ``platoon sim`` (core.simulator's sampled
simulator and core.metrics.summary), and the pytest fixture, a thin wrapper of the API, gives the
summary of ``platoon run --json``. Bad input is refused, naming the parameter, before any process
starts.
"""
import json
from test.cli.summaries import differences
from test.cli.test_run_graph import PLATOON, RUN_TIMEOUT_S

import numpy as np
from platoon_ros import graph
from platoon_ros.core.metrics import summary
from platoon_ros.core.simulator import SimResult, simulate_sampled
from platoon_ros.graph.scenarios import load
from platoon_ros.pytest_plugin import Platoon
import pytest


@pytest.mark.slow
def test_a_lockstep_run_from_python_gives_the_summary_of_platoon_sim(tmp_path, ros_domain,
                                                                     monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', str(ros_domain))
    result = graph.run('paper_delay', mode='lockstep', layout='composed', duration_s=2.0,
                       run_dir=tmp_path / 'run')
    scenario = load('paper_delay', 2.0)
    expected = simulate_sampled(scenario)
    assert differences(summary(scenario, expected), result.summary) == []
    assert result.summary['mode'] == 'graph-lockstep'
    assert set(result.traces) == set(SimResult.SERIES)
    assert result.traces['u'].shape == expected.u.shape == (201, 6)
    assert np.array_equal(result.traces['u'][:-1], expected.u[:-1]), 'controls differ from sim'
    assert result.health is None and result.bag is None and result.run_dir == tmp_path / 'run'
    assert result.bag_problems == [] and result.external_problems == []
    assert result.timing['processes'] == 1 and result.wall_s > result.timing['run_wall_s'] > 0
    assert (tmp_path / 'run' / 'logs').is_dir()


@pytest.mark.slow
def test_the_fixture_and_platoon_run_json_give_the_same_summary(process_group, tmp_path):
    fixture = Platoon(tmp_path / 'fixture').run('compare_base', duration_s=1.0, composed=True)
    child = process_group.start('run', PLATOON + [
        'run', 'compare_base', '--duration', '1', '--composed', '--quiet', '--json',
        str(tmp_path / 'run.json')])
    child.wait(RUN_TIMEOUT_S)
    assert child.popen.returncode == 0, child.output_tail(40)
    cli = json.loads((tmp_path / 'run.json').read_text())
    assert differences(fixture.summary, cli) == []
    assert fixture.summary['mode'] == cli['mode'] == 'graph-lockstep'
    assert set(cli) - set(fixture.summary) == {'wall_time_s', 'timing'}
    assert (fixture.bag / 'metadata.yaml').exists()


@pytest.mark.parametrize('options, words', [
    ({'mode': 'fast'}, "mode: expected one of lockstep, realtime, got 'fast'"),
    ({'layout': 'spread'}, 'layout: expected per-node, composed, an integer >= 0'),
    ({'layout': -1}, 'layout: expected per-node, composed, an integer >= 0'),
    ({'duration_s': -1.0}, 'duration_s -1: expected a finite number > 0'),
])
def test_bad_input_is_refused_naming_the_parameter(tmp_path, options, words):
    with pytest.raises(graph.GraphError, match=words):
        graph.run('paper_delay', run_dir=tmp_path / 'run', **options)
    assert not (tmp_path / 'run').exists()


def test_an_unknown_scenario_and_an_existing_bag_are_refused(tmp_path):
    with pytest.raises(graph.GraphError, match="unknown scenario 'no_such_scenario'"):
        graph.run('no_such_scenario')
    (tmp_path / 'bag').mkdir()
    with pytest.raises(graph.GraphError, match='record .*bag: already exists'):
        graph.run('paper_delay', record=tmp_path / 'bag')
