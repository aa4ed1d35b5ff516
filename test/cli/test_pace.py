"""--pace and --force-pace of platoon run, and the capacity rule of platoon_ros.graph.pace."""
from platoon_ros.cli.main import main
from platoon_ros.graph import GraphError
from platoon_ros.graph import pace as pacing
from platoon_ros.graph.pace import CALIBRATION_DIR, choose_pace, pace_of_rate, pace_value
from platoon_ros.graph.scenarios import load
import pytest


@pytest.fixture
def lockstep_at(monkeypatch):
    """Return a function that makes the calibration's lockstep run go at a real-time factor."""
    runs = []

    def at(factor):
        def run_graph(scenario, mode, run_dir, containers=None, timing=None, say=None):
            run_dir.mkdir(parents=True)
            runs.append((scenario.duration_s, mode, containers, run_dir.name))
            timing['run_wall_s'] = scenario.duration_s / factor
        monkeypatch.setattr(pacing, 'run_graph', run_graph)
        return runs
    return at


def test_the_pace_is_half_the_lockstep_rate_in_steps_at_most_one():
    assert pace_of_rate(0.19) == 0.05
    assert pace_of_rate(0.5) == 0.25
    assert pace_of_rate(1.18) == pytest.approx(0.55)
    assert pace_of_rate(3.0) == 1.0
    assert pace_of_rate(0.01) == 0.05, 'at least one step'
    with pytest.raises(ValueError, match='factor'):
        pace_of_rate(0.0)


def test_auto_calibrates_the_same_plan_in_lockstep_for_two_seconds_in_the_run_directory(
        lockstep_at, tmp_path):
    runs = lockstep_at(0.8)
    said = []
    assert choose_pace('auto', False, load('paper_delay'), 1, tmp_path, said.append) == (0.4, 0.4)
    assert runs == [(2.0, 'lockstep', 1, CALIBRATION_DIR)]
    assert 'real-time factor 0.80, so this machine holds pace 0.4' in said[0]
    assert not (tmp_path / CALIBRATION_DIR).exists(), 'the calibration leaves nothing'


def test_an_explicit_pace_is_checked_refused_above_capacity_unless_insisted(
        lockstep_at, tmp_path):
    runs = lockstep_at(0.8)
    assert choose_pace(0.3, False, load('paper_delay'), 0, tmp_path, print) == (0.3, 0.4)
    refusal = r'pace 0.9: this machine holds pace 0.4 .* pace 0.4, or insist with --force-pace'
    with pytest.raises(GraphError, match=refusal):
        choose_pace(0.9, False, load('paper_delay'), 0, tmp_path, print)
    assert len(runs) == 2
    assert choose_pace(0.9, True, load('paper_delay'), 0, tmp_path, print) == (0.9, None)
    assert len(runs) == 2, 'an insisted pace is not calibrated'
    with pytest.raises(GraphError, match='force_pace: expected an explicit pace'):
        choose_pace('auto', True, load('paper_delay'), 0, tmp_path, print)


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
