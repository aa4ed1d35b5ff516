"""--pace and --force-pace of platoon run, and the capacity rule of platoon_ros.graph.pace."""
from types import SimpleNamespace

import numpy as np
from platoon_ros.cli.main import main
from platoon_ros.core.health import PLANT_STATUS
from platoon_ros.graph import GraphError
from platoon_ros.graph import pace as pacing
from platoon_ros.graph.pace import CALIBRATION_DIR, choose_pace, pace_of_rate, pace_value
from platoon_ros.graph.scenarios import load
import pytest


class Machine:
    """
    A stand-in for the calibration's runs (no DDS): lockstep at a real-time factor, realtime held.

    Up to ``holds`` a warm-up keeps its pace; above it, ``slipped`` of its ticks came up to
    ``slip_s`` (s) late and ``late`` of each vehicle's controls missed their period (shares).
    Each vehicle's first ``start_late`` controls came late whatever the pace, before the plant's
    status of period ``STATUS_PERIOD`` (a run's start). Each follower held a predecessor control
    in ``held`` of its periods after that status, plus ``links_held`` periods in all whatever the
    pace (its links' losses).
    """

    #: The period of the first status of each node after the start's settle (1 s at 10 ms).
    STATUS_PERIOD = 100

    def __init__(self, factor, holds=1.0, slipped=0.05, slip_s=0.005, late=0.0, start_late=0,
                 held=0.0, links_held=0):
        self.factor, self.holds = factor, holds
        self.slipped, self.slip_s, self.late = slipped, slip_s, late
        self.start_late, self.held, self.links_held = start_late, held, links_held
        self.runs = []

    def run_graph(self, scenario, mode, run_dir, containers=None, timing=None, say=None,
                  statuses=None, pace=1.0, settled=None):
        """Record the run as (duration s, mode, pace, containers, run dir), measure as above."""
        run_dir.mkdir(parents=True)
        self.runs.append((scenario.duration_s, mode, pace, containers, run_dir.name))
        periods = round(scenario.duration_s / scenario.control_period_s)
        if mode == 'lockstep':
            timing['run_wall_s'] = scenario.duration_s / self.factor
        else:
            assert settled[0] == 50, "the vehicles' slip settle: 0.5 s"
            n = scenario.n_vehicles
            statuses[PLANT_STATUS] = self.plant_status(pace, periods, n)
            settled[1][PLANT_STATUS] = {'period': str(self.STATUS_PERIOD),
                                        'late_controls': str([self.start_late] * n)}
            over = pace > self.holds + 1e-9
            held = round(self.held * (periods - self.STATUS_PERIOD)) if over else 0
            for k in range(1, n):
                name = f'platoon/vehicle_{k}'
                statuses[name] = {'period': str(periods), 'predecessor_held': str(
                    held + (self.links_held if k == 1 else 0))}
                settled[1][name] = {'period': str(self.STATUS_PERIOD), 'predecessor_held': '0'}
        return SimpleNamespace(t=np.zeros(periods + 1)), 1.0

    def plant_status(self, pace, periods, n_vehicles):
        """Return the plant's final status of a warm-up at ``pace`` of ``periods``."""
        over = pace > self.holds + 1e-9
        late = self.start_late + (round(self.late * (periods - self.STATUS_PERIOD)) if over else 0)
        return {'pace': str(pace), 'periods': str(periods),
                'tick_wall_s': str(periods * 0.01 / pace), 'slip_events': str(periods),
                'slipped': str(round(self.slipped * periods) if over else 0),
                'slip_max_s': str(self.slip_s if over else 0.001),
                'late_controls': str([late] * n_vehicles)}

    @property
    def paces(self):
        """Return the paces of the warm-ups so far."""
        return [pace for _, mode, pace, _, _ in self.runs if mode == 'realtime']


@pytest.fixture
def machine(monkeypatch):
    """Return a function that makes the calibration's runs those of a :class:`Machine`."""
    def at(*args, **kwargs):
        stand_in = Machine(*args, **kwargs)
        monkeypatch.setattr(pacing, 'run_graph', stand_in.run_graph)
        return stand_in
    return at


def test_the_pace_is_half_the_lockstep_rate_in_steps_at_most_one():
    assert pace_of_rate(0.19) == 0.05
    assert pace_of_rate(0.5) == 0.25
    assert pace_of_rate(1.18) == pytest.approx(0.55)
    assert pace_of_rate(3.0) == 1.0
    assert pace_of_rate(0.01) == 0.05, 'at least one step'
    with pytest.raises(ValueError, match='factor'):
        pace_of_rate(0.0)


def test_auto_calibrates_in_lockstep_then_checks_that_pace_in_a_realtime_warm_up(
        machine, tmp_path):
    quiet = machine(0.8)
    said = []
    assert choose_pace('auto', False, load('paper_delay'), 1, tmp_path, said.append) == (0.4, 0.4)
    # 2 s of lockstep, then at least 400 periods at pace 0.4, in the run directory.
    assert quiet.runs == [(2.0, 'lockstep', 1.0, 1, CALIBRATION_DIR),
                          (4.0, 'realtime', 0.4, 1, CALIBRATION_DIR)]
    assert 'real-time factor 0.80, so pace 0.4 to try first' in said[0]
    assert said[1].startswith('pace: warm-up at 0.4 (realtime, 4 s): held: pace 0.4: held')
    assert 'so this machine holds pace 0.4 for this plan' in said[2]
    assert len(said) == 3
    assert not (tmp_path / CALIBRATION_DIR).exists(), 'the calibration leaves nothing'


def test_a_warm_up_that_slips_tries_two_thirds_of_its_pace_stepped(machine, tmp_path):
    # Beside CPU hogs: lockstep 0.6, yet only 0.1 holds: 0.3, then 0.2, then 0.133 stepped.
    hogs = machine(0.6, holds=0.1)
    said = []
    assert choose_pace('auto', False, load('paper_delay'), 0, tmp_path, said.append) == (0.1, 0.1)
    assert hogs.paces == [0.3, 0.2, 0.1]
    assert [line.split(':')[2].strip() for line in said[1:4]] == [
        'did not hold', 'did not hold', 'held']
    assert 'INVALID: the machine did not hold pace 0.3' in said[1]
    assert 'so this machine holds pace 0.1 for this plan' in said[4]
    assert [duration for duration, *_ in hogs.runs] == [2.0, 4.0, 4.0, 4.0], '400 periods each'


def test_a_warm_up_with_more_than_half_a_percent_of_its_controls_late_did_not_hold(
        machine, tmp_path):
    late = machine(0.8, holds=0.25, slipped=0.0, late=0.0075)
    said = []
    chosen = choose_pace('auto', False, load('paper_delay'), 0, tmp_path, said.append)
    assert chosen == (0.25, 0.25)
    assert late.paces == [0.4, 0.25], 'not INVALID, yet it did not hold: a run allows 1 %'
    assert 'did not hold: pace 0.4: held' in said[1]
    # 2 of each vehicle's 300 periods after its start, 6 vehicles.
    assert 'after its start (from period 100), 12 of 1800 controls late' in said[1]


def test_a_warm_up_leaves_the_late_controls_of_its_start_out_of_its_share(machine, tmp_path):
    # 4 of each vehicle's first 100 controls late (24 of 2400: 1 %), none after: its start's cost.
    start = machine(0.8, start_late=4)
    said = []
    assert choose_pace('auto', False, load('paper_delay'), 0, tmp_path, said.append) == (0.4, 0.4)
    assert start.paces == [0.4]
    assert said[1].startswith('pace: warm-up at 0.4 (realtime, 4 s): held: ')
    assert said[1].endswith('; after its start (from period 100), 0 of 1800 controls late, '
                            '0 of 1500 follower periods held')


def test_a_warm_up_whose_followers_held_their_predecessor_control_did_not_hold(
        machine, tmp_path):
    # Controls on time, yet 1.2 % of the followers' periods without the predecessor's in time.
    held = machine(0.8, holds=0.25, slipped=0.0, held=0.012)
    said = []
    chosen = choose_pace('auto', False, load('paper_delay'), 0, tmp_path, said.append)
    assert chosen == (0.25, 0.25)
    assert held.paces == [0.4, 0.25]
    assert 'did not hold: pace 0.4: held' in said[1]
    assert '0 of 1800 controls late, 20 of 1500 follower periods held' in said[1]


def test_the_periods_held_by_the_scenarios_own_lost_links_are_not_the_machines(machine, tmp_path):
    bursty = load('paper_delay_bursty')
    lost = pacing._held_offline(bursty.with_duration(4.0))
    assert lost > 0.01 * 1500, "platoon sim's own held periods would not hold"
    links = machine(0.8, links_held=lost)
    said = []
    assert choose_pace('auto', False, bursty, 0, tmp_path, said.append) == (0.4, 0.4)
    assert links.paces == [0.4]
    assert said[1].endswith(', 0 of 1500 follower periods held')


def test_no_pace_held_is_refused_naming_the_paces_measured(machine, tmp_path):
    hogs = machine(0.6, holds=0.01)
    refusal = (r'pace auto: this machine held none of the paces tried for this plan \(lockstep '
               r'real-time factor 0.60, warm-ups at 0.3, 0.2, 0.1\); insist on one with '
               r'--force-pace')
    with pytest.raises(GraphError, match=refusal):
        choose_pace('auto', False, load('paper_delay'), 0, tmp_path, print)
    assert hogs.paces == [0.3, 0.2, 0.1], 'at most three warm-ups'


def test_the_warm_ups_end_at_the_lowest_pace(machine, tmp_path):
    slow = machine(0.1, holds=0.01)
    with pytest.raises(GraphError, match=r'warm-ups at 0.05\)'):
        choose_pace('auto', False, load('paper_delay'), 0, tmp_path, print)
    assert slow.paces == [0.05], 'no pace below one step'


def test_an_explicit_pace_is_checked_refused_with_the_pace_that_held_unless_insisted(
        machine, tmp_path):
    quiet = machine(0.8)
    assert choose_pace(0.3, False, load('paper_delay'), 0, tmp_path, print) == (0.3, 0.3)
    assert quiet.paces == [0.3], 'its own warm-up'
    refusal = (r'pace 0.9: this machine holds pace 0.4 at most .* at --pace auto or at most 0.4, '
               r'or insist with --force-pace')
    with pytest.raises(GraphError, match=refusal):
        choose_pace(0.9, False, load('paper_delay'), 0, tmp_path, print)
    assert quiet.paces == [0.3], "above the lockstep's pace: refused without a warm-up"
    assert choose_pace(0.9, True, load('paper_delay'), 0, tmp_path, print) == (0.9, None)
    assert len(quiet.runs) == 3, 'an insisted pace is not calibrated'
    with pytest.raises(GraphError, match='force_pace: expected an explicit pace'):
        choose_pace('auto', True, load('paper_delay'), 0, tmp_path, print)


def test_an_explicit_pace_that_slipped_is_refused_with_the_lower_one_that_held(
        machine, tmp_path):
    hogs = machine(0.8, holds=0.2)
    with pytest.raises(GraphError, match=r'pace 0.3: this machine holds pace 0.2 for this plan'):
        choose_pace(0.3, False, load('paper_delay'), 0, tmp_path, print)
    assert hogs.paces == [0.3, 0.2]


@pytest.mark.parametrize('value', [0, 1.5, 'fast', None, float('nan')])
def test_the_library_refuses_a_bad_pace_naming_it(value):
    with pytest.raises(GraphError, match='pace: expected auto or simulated seconds per wall '
                                         'second in'):
        pace_value(value)


@pytest.mark.parametrize('argv, words', [
    (['--mode', 'realtime', '--pace', '2'], '--pace: expected auto or simulated seconds per wall '
                                            "second in (0, 1], got '2'"),
    (['--mode', 'realtime', '--pace', 'fast'], '--pace: expected auto'),
    (['--pace', '0.5'], '--pace: expected a realtime run (--mode realtime), got --mode lockstep'),
    (['--pace', '0.5', '--force-pace'], '--pace: expected a realtime run'),
    (['--mode', 'realtime', '--force-pace'], '--force-pace: expected an explicit --pace R'),
])
def test_a_bad_pace_is_refused_before_anything_runs(capsys, argv, words):
    try:  # argparse exits, a CliError is main's exit status
        status = main(['run', 'paper_baseline', *argv])
    except SystemExit as exit_:
        status = exit_.code
    assert status == 2
    assert words in capsys.readouterr().err


def test_a_warm_up_is_at_most_the_scenario(machine, tmp_path):
    short = machine(0.8)
    choose_pace('auto', False, load('paper_delay').with_duration(3.0), 0, tmp_path, print)
    assert [duration for duration, *_ in short.runs] == [2.0, 3.0]
