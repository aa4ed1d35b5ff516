"""
``platoon run`` through faulty links.

Lockstep runs under bursty loss and an outage publish what the offline simulator's emulated links
give (core/network.py), bit for bit, and the followers say on /diagnostics that they degraded. A
paced realtime run keeps an outage's window in simulated time.
"""
from test.cli.test_run_graph import (oracle, paced_platoon_run, PLATOON, platoon_run,
                                     scenario_file)
from test.machine import graph_pace

import numpy as np
from platoon_ros.bag.decode import decode
from platoon_ros.bag.reader import BagReader
from platoon_ros.nodes import interfaces as ifc
import pytest

pytestmark = pytest.mark.slow

BURSTY = {'delay_model': 'uniform', 'delay_s': 0.2, 'jitter_s': 0.2, 'ge_p_good_to_bad': 0.05,
          'ge_p_bad_to_good': 0.2}


@pytest.mark.parametrize('name,links', [
    ('bursty', BURSTY),
    ('outage', {
        'outages_s': [[1.0, 1.6]],
        'duplicate_probability': 0.1,
        'duplicate_delay_s': 0.05
    }),
])
def test_lockstep_runs_through_faulty_links_match_the_emulated_links(process_group, tmp_path, name,
                                                                     links):
    path = scenario_file(tmp_path, name, extends='paper_delay', duration_s=3.0, seed=3,
                         links=links)
    bag = tmp_path / f'{name}_bag'
    summary, truth = platoon_run(process_group, tmp_path, name, path, '--record', str(bag))
    expected = oracle(path)
    sources = expected.extra['link_sources']
    # the faults made every follower degrade
    assert all(s['autonomous'] > 0 for s in sources), sources
    assert np.array_equal(truth['u'][:-1],
                          expected.u[:-1]), 'controls differ from the emulated links'
    assert np.array_equal(truth['y'], expected.y)
    assert summary['collision'] is False and summary['min_gap_m'] > 0.0
    # The bag says when and why each follower degraded.
    modes = {}
    for message in BagReader(bag).messages([ifc.DIAGNOSTICS]):
        for status in decode(message).status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name.startswith('platoon/vehicle_') and 'mode_reason' in values:
                modes.setdefault(status.name, []).append((values['mode'], values['mode_reason']))
    assert sorted(modes) == [f'platoon/vehicle_{k}' for k in range(1, 6)]  # the followers
    for name_, seen in modes.items():
        assert any(mode == 'autonomous' and 'no predecessor control for '
                                            'period' in reason for mode, reason in seen), \
            (name_, seen)
    # A degraded follower replays exactly too: the relay's watermarks are in the bag.
    replay = process_group.start(f'replay_{name}',
                                 PLATOON + ['replay', str(bag), '--vehicle', '3'])
    assert replay.wait(120) == 0, replay.output_tail(20)
    assert '300 controls compared: largest |replayed - recorded| = 0 m/s^2' in replay.stdout(
    ), replay.stdout()


@pytest.mark.realtime
def test_a_paced_realtime_outage_loses_the_controls_sent_in_its_window_of_simulated_time(
        process_group, tmp_path):
    """
    Every link down for 0.5 s of simulated time, in a paced realtime run.

    The window is in the run's simulated time, not the wall clock: each relay loses the controls it
    receives within the 0.5 s of the window by its paced clock (the origin of a realtime message
    is when the relay received it, platoon_ros.nodes.delay_relay), whatever the pace: the 50 of
    periods 200 to 249, one more or less where a control sent at an edge of the window came a
    few ms late (a loaded machine: link_4_5 lost 49 once). Every follower holds, then drives
    autonomously (hold_limit_s 0.1 s), and comes back. At half the pace the
    calibration gives (test.machine.graph_pace), as the killed-vehicle test runs: at the full
    pace, a run beside another engineer's suite (load 14 on 2 cores) slipped in 1.8 % of vehicle
    3's periods, INVALID (the machine's).
    """
    path = scenario_file(tmp_path, 'outage_rt', extends='paper_delay', duration_s=4.0,
                         links={'outages_s': [[2.0, 2.5]]})
    pace = graph_pace() / 2
    summary, _, bag = paced_platoon_run(process_group, tmp_path, 'outage_rt', path, '--mode',
                                        'realtime', '--pace', f'{pace:g}', '--force-pace',
                                        '--quiet', record=True)
    assert not summary['pace']['invalid'], summary['pace']
    assert summary['collision'] is False and summary['min_gap_m'] > 0.0
    links, modes = {}, {}
    for message in BagReader(bag).messages([ifc.DIAGNOSTICS]):
        for status in decode(message).status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name.startswith('platoon/link_'):
                links[status.name] = values  # the last status of each relay counts
            elif status.name.startswith('platoon/vehicle_') and 'mode_reason' in values:
                modes.setdefault(status.name, []).append(values['mode'])  # a follower's
    assert sorted(links) == [f'platoon/link_{k - 1}_{k}' for k in range(1, 6)]
    for name, values in links.items():
        assert 49 <= int(values['lost_outage']) <= 51, (name, values)
    assert sorted(summary['health']['autonomous_by_vehicle']) == ['1', '2', '3', '4', '5'], \
        summary['health']['line']
    assert sorted(modes) == [f'platoon/vehicle_{k}' for k in range(1, 6)]
    for name, seen in modes.items():
        assert seen[-1] == 'cooperative', (name, seen)
