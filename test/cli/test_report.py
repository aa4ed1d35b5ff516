"""
``platoon report`` on bags written from the offline simulator.

``platoon report`` on bags written from the offline simulator (the graph runs are in
test_recorded_run.py): the summary of ``platoon sim``, the per-follower and per-link numbers, the
HTML page, and a truncated bag reported as far as it was recovered.
"""
import json
import re
from test.cli.platoon_bags import LINK_STATISTICS, write_simulated_bag
from test.cli.summaries import differences
from test.core.scenarios import SCENARIO_DIR

import numpy as np
from platoon_ros.cli.main import main
from platoon_ros.cli.report import build_report, format_report
from platoon_ros.core.metrics import summary
import pytest


@pytest.fixture(scope='module')
def baseline_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('bags') / 'paper_baseline'
    result = write_simulated_bag(path, SCENARIO_DIR / 'paper_baseline.yaml', 2.0,
                                 chunk_size_bytes=16_384)
    return path, result


@pytest.fixture(scope='module')
def delay_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('bags') / 'paper_delay'
    result = write_simulated_bag(path, SCENARIO_DIR / 'paper_delay.yaml', 2.0)
    return path, result


def test_summary_is_the_summary_of_platoon_sim(baseline_bag):
    path, result = baseline_bag
    report, _, scenario = build_report(path)
    expected = summary(scenario, result)
    assert report['mode'] == 'graph-lockstep' and expected['mode'] == 'sampled'
    assert differences(expected, report, tolerance=0.0) == []
    assert report['complete'] and report['warnings'] == []


def test_the_bag_of_an_interrupted_run_is_incomplete(tmp_path):
    write_simulated_bag(tmp_path / 'bag', SCENARIO_DIR / 'paper_baseline.yaml', 0.5,
                        plant_status=False)
    report, _, _ = build_report(tmp_path / 'bag')
    assert not report['complete']
    assert report['warnings'] == [
        'the run did not end in this bag (no final platoon/plant status: interrupted?): '
        "it holds 0.5 s of the scenario's 0.5 s"
    ]


def test_followers(baseline_bag):
    path, result = baseline_bag
    report, _, scenario = build_report(path)
    followers = report['followers']
    assert len(followers['spacing_error_rms_m']) == len(
        followers['lyapunov_bound_violations']) == 5
    assert len(followers['string_gain_l2']) == len(followers['string_gain_peak']) == 4
    errors = result.z_reg - scenario.equilibrium_gap_m
    assert followers['spacing_error_max_m'] == pytest.approx(np.max(np.abs(errors), axis=0),
                                                             abs=1e-6)
    assert followers['head_to_tail_l2'] == pytest.approx(
        followers['spacing_error_l2'][-1] / followers['spacing_error_l2'][0])
    assert followers['local_control_max_mps2'] == pytest.approx(
        np.max(np.abs(result.u_local[:-1]), axis=0), abs=1e-6)


def test_links_and_topics(delay_bag):
    path, result = delay_bag
    report, _, _ = build_report(path)
    sent = len(result.t) - 1
    for k, link in enumerate(report['links'], start=1):
        assert link['link'] == f'link_{k - 1}_{k}'
        assert (link['controls_sent'], link['controls_received'],
                link['controls_altered']) == (sent, sent - 20, 0)
        assert {key: link[key] for key in LINK_STATISTICS} == LINK_STATISTICS
    assert report['topics']['/plant/ground_truth']['messages'] == len(result.t)
    assert report['topics']['/vehicle_2/control'] == {
        'type': 'geometry_msgs/msg/AccelStamped',
        'messages': sent
    }


def test_json_plots_and_html(delay_bag, tmp_path, capsys):
    path, _ = delay_bag
    out = tmp_path / 'report'
    assert main(['report',
                 str(path), '--json',
                 str(out / 'report.json'), '--plots',
                 str(out)]) == 0
    report = json.loads((out / 'report.json').read_text())
    page = (out / 'index.html').read_text()
    images = re.findall(r'<img src="([^"]+)"', page)
    assert images == ['paper_delay_absolute.png', 'paper_delay_relative.png']
    assert all((out / image).stat().st_size > 10_000 for image in images)
    for key in ('min_gap_m', 'max_abs_rel_speed_mps', 'equilibrium_gap_m'):
        assert f'{report[key]:.6g}' in page, key
    assert ', '.join(f'{g:.6g}' for g in report['final_gaps_m']) in page
    assert '<script' not in page
    text = capsys.readouterr().out
    assert f"min gap (m)          {report['min_gap_m']:.4f}" in text
    assert ('link_4_5: 180 of 200 controls arrived (20 still on their way at the end, 0 lost or '
            'late), 0 altered; relay at 2.00 s: 99 delivered, 1 dropped') in text


def test_a_realtime_bag_gives_times_from_period_0_and_the_run_s_health_line(tmp_path, capsys):
    # A realtime run stamps with the wall clock (period 0 at t0) and has no /clock.
    t0_ns = 1_766_000_000 * 10**9
    path = tmp_path / 'realtime'
    write_simulated_bag(path, SCENARIO_DIR / 'paper_delay.yaml', 2.0, t0_ns=t0_ns, clock=False)
    report, _, _ = build_report(path)
    assert report['mode'] == 'graph-realtime'
    assert [link['status_stamp_s'] for link in report['links']] == pytest.approx([2.0] * 5)
    # The bag holds the plant's and the links' statuses, none of the vehicles': platoon run's
    # health line (platoon_ros.core.health.run_health) says so.
    health = report['health']
    assert health['degraded'] and health['missing_statuses'] == [
        f'platoon/vehicle_{k}' for k in range(6)]
    assert main(['report', str(path)]) == 0
    out = capsys.readouterr().out
    assert 'relay at 2.00 s: 99 delivered' in out
    assert f"\n{health['line']}\n" in out and health['line'].startswith('health: DEGRADED: ')
    assert 'no status from platoon/vehicle_0' in health['line']


def test_a_lockstep_bag_has_no_health_line(delay_bag, capsys):
    report, _, _ = build_report(delay_bag[0])
    assert 'health' not in report
    assert main(['report', str(delay_bag[0])]) == 0
    assert 'health:' not in capsys.readouterr().out


def test_the_follower_table_keeps_its_columns_for_a_diverged_run(delay_bag):
    report, _, _ = build_report(delay_bag[0])
    report['followers']['local_control_rms_mps2'][2] = 1.234e13
    report['followers']['spacing_error_max_m'][0] = -5.0e9
    text = format_report(report)
    header = next(line for line in text.splitlines() if line.startswith('follower  '))
    rows = [line for line in text.splitlines() if re.match(r' {7}[1-5]  ', line)]
    assert len(rows) == 5
    widths = [len(header.split('  (')[0])] + [len(row) for row in rows]
    assert len(set(widths)) == 1, text
    assert '1.2e+13' in rows[2] and '-5.00e+09' in rows[0]


def test_truncated_bag_is_reported_as_far_as_it_was_recovered(baseline_bag, tmp_path, capsys):
    path, result = baseline_bag
    cut = tmp_path / 'cut'
    cut.mkdir()
    (mcap,) = path.glob('*.mcap')
    data = mcap.read_bytes()
    # no metadata.yaml, no footer: as after a kill
    (cut / mcap.name).write_bytes(data[:len(data) // 2])
    assert main(['report', str(cut), '--json', str(tmp_path / 'cut.json')]) == 0
    assert 'truncated, recovered' in capsys.readouterr().err
    report = json.loads((tmp_path / 'cut.json').read_text())
    assert not report['complete'] and 'truncated' in report['warnings'][0]
    periods = round(report['duration_s'] / 0.01)
    assert 0 < periods < len(result.t) - 1
    # What was recovered is the run up to there.
    assert report['min_gaps_m'] == pytest.approx(
        np.min(result.gaps_m[:periods + 1], axis=0).tolist(), abs=0)


@pytest.mark.parametrize('base,event', [('paper_merge', {'at_s': 0.2, 'merge': 6, 'behind': 2}),
                                        ('paper_leave', {'at_s': 0.2, 'leave': 3})])
def test_a_lane_event_is_reported_in_lane_order_as_platoon_sim_gives_it(tmp_path, base, event):
    for source in SCENARIO_DIR.glob('*.yaml'):
        (tmp_path / source.name).write_text(source.read_text())
    scenario_path = tmp_path / f'{base}_early.yaml'
    scenario_path.write_text(
        f'extends: {base}\nname: {base}_early\nevents: [{json.dumps(event)}]\n')
    result = write_simulated_bag(tmp_path / 'bag', scenario_path, 0.5)
    report, _, scenario = build_report(tmp_path / 'bag')
    assert differences(summary(scenario, result), report, tolerance=0.0) == []
    assert report['complete'] and report['warnings'] == [] and report['collision'] is False
    # Each relay's input is its follower's lane predecessor's control: only those of the last theta
    # are in flight at the end (none for vehicle 3, which left), none is altered.
    m = scenario.delay_periods
    in_flight = {'paper_merge': [m] * 6, 'paper_leave': [m, m, 0, m, m]}[base]
    assert [link['controls_not_received'] for link in report['links']] == in_flight
    assert all(link['controls_altered'] == 0 for link in report['links'])
