"""
``platoon run`` with an attacked link and the own-sensor check on.

The relay forges the link's values inside the core link, as the offline string does, and the
followers run the same check: a lockstep run publishes what ``platoon sim`` computes, bit for bit,
and the attacked follower says on /diagnostics that it distrusts its predecessor's control. So
``platoon attack --ros`` gives the offline study's rows. The report of the run's bag replays each
follower's check (platoon_ros.graph.recorded.replayed_residuals): the residual of every period is
the offline one, bit for bit, and its plot is on the report's page.
"""
import json

from test.cli.test_run_graph import oracle, platoon_run, scenario_file

import numpy as np
from platoon_ros.bag.decode import decode
from platoon_ros.bag.reader import BagReader
from platoon_ros.cli.main import main
from platoon_ros.cli.report import build_report
from platoon_ros.nodes import interfaces as ifc
import pytest

pytestmark = pytest.mark.slow

NOISE = {'gap_std_m': 0.02, 'rel_speed_std_mps': 0.02, 'speed_std_mps': 0.02}


def test_a_lockstep_run_under_attack_matches_the_offline_study(process_group, tmp_path):
    path = scenario_file(tmp_path, 'attacked', extends='paper_delay', duration_s=3.0, seed=2,
                         sensors=NOISE, follower={'detector': True},
                         attacks=[{'kind': 'bias', 'link': 3, 'start_s': 1.5, 'duration_s': 1.0,
                                   'value': 5.0}])
    bag = tmp_path / 'attacked_bag'
    summary, truth = platoon_run(process_group, tmp_path, 'attacked', path, '--record', str(bag))
    expected = oracle(path)
    detections = expected.extra['detections']
    assert [len(d) for d in detections] == [0, 0, 1, 0, 0], detections
    assert 150 <= detections[2][0][0] <= 250  # after the attack's start (period 150) and theta
    assert np.array_equal(truth['u'][:-1], expected.u[:-1]), 'controls differ from the oracle'
    assert np.array_equal(truth['y'], expected.y)
    seen = {}
    for message in BagReader(bag).messages([ifc.DIAGNOSTICS]):
        for status in decode(message).status:
            values = {kv.key: kv.value for kv in status.values}
            if 'detector_detections' in values:
                seen[status.name] = max(seen.get(status.name, 0),
                                        int(values['detector_detections']))
    assert seen == {f'platoon/vehicle_{k}': int(k == 3) for k in range(1, 6)}, seen
    report, result, _ = build_report(bag)
    assert report['complete'], report['warnings']
    replayed, offline = result.extra['residuals'], expected.extra['residuals']
    assert replayed.residual_mps2.shape == offline.residual_mps2.shape == (301, 5)
    # every period the graph computed (not the last row: the run ends before its control)
    assert np.array_equal(replayed.residual_mps2[:-1], offline.residual_mps2[:-1], equal_nan=True)
    assert np.array_equal(replayed.threshold_mps2[:-1], offline.threshold_mps2[:-1],
                          equal_nan=True)
    assert np.isfinite(replayed.residual_mps2[100:-1]).all()  # the window decides after 0.25 s
    assert result.extra['detections'] == detections
    plots = tmp_path / 'report'
    assert main(['report', str(bag), '--plots', str(plots), '--quiet']) == 0
    assert (plots / 'attacked_residuals.png').stat().st_size > 0
    assert '<img src="attacked_residuals.png"' in (plots / 'index.html').read_text()


def test_platoon_attack_through_the_graph_gives_the_offline_rows(tmp_path, ros_domain,
                                                                 monkeypatch, capsys):
    """One attack, undefended and defended, through the graph: the offline rows, bit for bit."""
    monkeypatch.setenv('ROS_DOMAIN_ID', str(ros_domain))
    argv = ['attack', 'paper_delay', '--attacks', 'bias', '--start', '1.5', '--length', '1',
            '--duration', '3', '--seed', '2', '--quiet']
    rows = {}
    for how in ('offline', 'ros'):
        out = tmp_path / how
        assert main([*argv, '--out', str(out), *(['--ros'] if how == 'ros' else [])]) == 0
        rows[how] = json.loads((out / 'attacks.json').read_text())['rows']
    assert [row.pop('runner') for row in rows['offline']] == ['offline'] * 2
    assert [row.pop('runner') for row in rows['ros']] == ['ros-lockstep-composed'] * 2
    assert rows['ros'] == rows['offline']
    undefended, defended = rows['offline']
    assert undefended['detection_delay_s'] is None and undefended['detections'] == 0
    assert defended['detection_delay_s'] is not None and defended['false_alarms'] == 0
    assert 'ros-lockstep-composed' in capsys.readouterr().out  # the table says how each row ran
    assert sorted(path.name for path in (tmp_path / 'ros' / 'runs').iterdir()) == [
        '00_paper_delay_bias_detector_off', '01_paper_delay_bias_detector_on']
