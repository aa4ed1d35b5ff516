"""The verdict of ``platoon replay`` (platoon_ros.cli.replay._compare): exit status, words."""
from platoon_ros.cli.replay import _compare

T0_NS = 1_766_000_000 * 10**9  # a realtime run's period 0: a wall time
PERIOD_NS = 10_000_000


def controls(values):
    """``{stamp ns: u}`` of one control per period from T0_NS."""
    return {T0_NS + n * PERIOD_NS: u for n, u in enumerate(values)}


def verdict(replayed, mode, capsys):
    recorded = controls([0.5, 0.25, 0.125])
    status = _compare(recorded, replayed, sorted(recorded), T0_NS, PERIOD_NS, 1e-9, None,
                      (3, 'vehicle 2 computed in the run'), mode)
    return status, capsys.readouterr().out


def test_an_exact_replay_passes(capsys):
    status, out = verdict(controls([0.5, 0.25, 0.125]), 'realtime', capsys)
    assert status == 0 and 'PASS' in out and 'a realtime recording' not in out


def test_a_realtime_difference_fails_in_run_time_and_says_why(capsys):
    status, out = verdict(controls([0.5, 0.75, 0.125]), 'realtime', capsys)
    assert status == 1
    assert 'largest |replayed - recorded| = 0.5 m/s^2 at t = 0.010 s (period 1)' in out, out
    assert 'FAIL' in out and 'a realtime recording' in out and 'replays exactly' in out


def test_a_lockstep_difference_fails_without_the_realtime_reason(capsys):
    status, out = verdict(controls([0.5, 0.75, 0.125]), 'lockstep', capsys)
    assert status == 1 and 'FAIL' in out and 'a realtime recording' not in out


def test_a_missing_control_is_named_in_run_time(capsys):
    status, out = verdict(controls([0.5, 0.25]), 'realtime', capsys)
    assert status == 1
    assert '1 recorded controls were not replayed (the first at t = 0.020 s)' in out, out
