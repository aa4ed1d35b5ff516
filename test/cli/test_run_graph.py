"""
``platoon run``: the scenario through the real ROS graph over DDS on loopback, against the oracle.

Each run starts 12 processes (plant, 6 vehicles, 5 delay relays) on the test's own ROS domain; the
launcher waits for the graph to connect, waits for the plant to end the run and stops every
process. The offline simulator is the oracle.
"""
import json
import os
from pathlib import Path
import signal
import sys
from test.core.scenarios import SCENARIO_DIR
from test.machine import graph_pace, scaled
from test.procs import wait_until

import numpy as np
from platoon_ros.core.scenario import load_scenario
from platoon_ros.core.simulator import simulate_sampled
from platoon_ros.graph.exit_status import ExitStatus
from platoon_ros.graph.launcher import processes_whose_command
from platoon_ros.graph.recorded import plant_output
from platoon_ros.graph.runner import PLANT_OUTPUT
from platoon_ros.graph.scenarios import load
import pytest
import yaml

pytestmark = pytest.mark.slow

PLATOON = [sys.executable, '-m', 'platoon_ros.cli.main']
RUN_TIMEOUT_S = 240.0


def plant_record(run_dir, scenario):
    """
    Return the plant's record in ``run_dir`` of a run of ``scenario``.

    The plant's record in ``run_dir`` (platoon_ros.graph.recorded.PlantOutput) of a run of
    ``scenario`` (a name or path).
    """
    return plant_output(Path(run_dir) / PLANT_OUTPUT, load(str(scenario)))


def platoon_run(process_group, tmp_path, name, scenario, *options):
    """
    Run ``platoon run`` to completion.

    Returns (summary dict, ground truth dict: t, y, v, u, wall_s of
    platoon_ros.graph.recorded.GroundTruth).
    """
    child = start_run(process_group, tmp_path / name, name, scenario, options)
    child.wait(RUN_TIMEOUT_S)
    return _finished(child, tmp_path / name, scenario)


def paced_platoon_run(process_group, tmp_path, name, scenario, *options, record=False):
    """
    Run a realtime ``platoon run`` to completion, once more if the machine invalidated it.

    As :func:`platoon_run`, through :func:`unless_invalid`: the second run's directory is ``name``
    with ``_again``. With ``record``, each run records into the bag ``tmp_path / (its name +
    '_bag')``. Returns (summary dict, ground truth dict, the bag's directory or None).
    """
    def start(attempt):
        run_name = _attempt_name(name, attempt)
        bag = ['--record', str(tmp_path / f'{run_name}_bag')] if record else []
        return start_run(process_group, tmp_path / run_name, run_name, scenario,
                         [*options, *bag])
    child, attempt = unless_invalid(start, lambda child: child.wait(scaled(RUN_TIMEOUT_S)))
    run_name = _attempt_name(name, attempt)
    return (*_finished(child, tmp_path / run_name, scenario),
            tmp_path / f'{run_name}_bag' if record else None)


def unless_invalid(start, wait):
    """
    Start a realtime run and wait for it; start it once more if the machine invalidated it.

    A run whose clock slipped measured the machine, not the graph: it ends INVALID
    (platoon_ros.core.pacing, exit status ExitStatus.INVALID) and proves nothing of what a test
    checks. Now and then every process of this machine stalls at once, also at niceness -10 (a
    plant tick 0.3 s of wall time late in a paced run beside the other pytest worker, all six
    vehicles' readings late with it: docs/performance.md, "Stalls"), which no pace absorbs. So
    such a run is repeated once; a second INVALID fails the test with both runs' lines. This is
    the only repetition of the suite's wall-clock tests.

    :param start: ``start(attempt)`` starts run ``attempt`` (0, then 1: in a run directory of its
        own) and returns its test.procs.Child.
    :param wait: ``wait(child)`` returns once the run has ended.
    :return: ``(child, attempt)`` of the run that did not end INVALID.
    """
    first = start(0)
    wait(first)
    if first.popen.returncode != ExitStatus.INVALID:
        return first, 0
    second = start(1)
    wait(second)
    assert second.popen.returncode != ExitStatus.INVALID, (
        f'INVALID twice; the first run:\n{first.output_tail(12)}\nthe second run:\n'
        f'{second.output_tail(40)}')
    return second, 1


def _attempt_name(name, attempt):
    return name if attempt == 0 else f'{name}_again'


def start_run(process_group, run_dir, name, scenario, options, env=None):
    """Start ``platoon run scenario *options`` as child ``name``; its files in ``run_dir``."""
    return process_group.start(
        name, PLATOON + [
            'run',
            str(scenario), '--run-dir',
            str(run_dir), '--json',
            str(run_dir / 'summary.json'), *options
        ], env=env)


def _finished(child, run_dir, scenario):
    """Return (summary, ground truth dict) of a run that must have succeeded."""
    assert child.popen.returncode == 0, child.output_tail(40)
    return json.loads(
        (run_dir / 'summary.json').read_text()), plant_record(run_dir, scenario).truth._asdict()


def scenario_file(tmp_path, name, **overrides):
    """Return a scenario that extends a shipped one with top-level overrides (mappings merge)."""
    path = tmp_path / f'{name}.yaml'
    base = load_scenario(SCENARIO_DIR / f"{overrides.pop('extends')}.yaml")
    raw = {'extends': base.name, 'name': name, **overrides}
    (tmp_path / f'{base.name}.yaml').write_text((SCENARIO_DIR / f'{base.name}.yaml').read_text())
    for parent in ('paper_baseline', 'paper_heterogeneous'):
        (tmp_path / f'{parent}.yaml').write_text((SCENARIO_DIR / f'{parent}.yaml').read_text())
    path.write_text(yaml.safe_dump(raw))
    return path


def oracle(path):
    return simulate_sampled(load_scenario(path))


def test_lockstep_baseline_reproduces_platoon_sim_at_every_period(process_group, tmp_path):
    path = scenario_file(tmp_path, 'baseline_3s', extends='paper_baseline', duration_s=3.0)
    summary, truth = platoon_run(process_group, tmp_path, 'baseline', path)
    expected = oracle(path)
    assert truth['y'].shape == expected.y.shape == (301, 6)
    gaps = truth['y'][:, :-1] - truth['y'][:, 1:]
    assert np.max(np.abs(gaps - expected.gaps_m)) < 1e-9
    assert np.array_equal(truth['u'][:-1], expected.u[:-1]), 'controls differ from the oracle'
    assert summary['collision'] is False and summary['final_gaps_m'] == pytest.approx(
        list(expected.gaps_m[-1]))


def test_two_lockstep_runs_with_the_same_seed_publish_identical_controls(process_group, tmp_path):
    path = scenario_file(
        tmp_path, 'noisy_jitter', extends='paper_delay', duration_s=2.0, seed=11, sensors={
            'gap_std_m': 0.02,
            'rel_speed_std_mps': 0.02,
            'speed_std_mps': 0.01
        }, links={
            'delay_model': 'uniform',
            'delay_s': 0.2,
            'jitter_s': 0.1
        })
    _, first = platoon_run(process_group, tmp_path, 'first', path)
    _, second = platoon_run(process_group, tmp_path, 'second', path)
    assert np.array_equal(first['u'], second['u'], equal_nan=True)
    assert np.array_equal(first['y'], second['y'])
    # And the offline simulator with the same seed draws the same noise.
    assert np.array_equal(first['u'][:-1], oracle(path).u[:-1])


def test_paper_delay_through_the_relays_matches_the_offline_delayed_run(process_group, tmp_path):
    constant = scenario_file(tmp_path, 'delay_constant', extends='paper_delay', duration_s=8.0)
    jitter = scenario_file(tmp_path, 'delay_jitter', extends='paper_delay', duration_s=8.0,
                           links={'delay_model': 'uniform', 'delay_s': 0.2, 'jitter_s': 0.15})
    summary, truth = platoon_run(process_group, tmp_path, 'constant', constant)
    expected = oracle(constant)
    assert np.max(np.abs(truth['y'] - expected.y)) < 1e-9
    assert summary['collision'] is False and summary['min_gap_m'] > 1.9
    zv = np.abs(truth['v'][:, :-1] - truth['v'][:, 1:])
    assert zv[-1].max() < 0.1 * zv[:100].max(), 'relative speeds must settle'
    # Delays jittering in [0.05, 0.2] s below theta: the stamps absorb the jitter exactly.
    _, jittered = platoon_run(process_group, tmp_path, 'jitter', jitter)
    assert np.array_equal(jittered['y'], truth['y'])


def test_strict_makes_a_collision_exit_1_after_the_summary(process_group, tmp_path):
    # The potential with the sign as printed in the paper pushes the followers into their
    # predecessors: follower 1 collides at 0.52 s (platoon sim says the same).
    path = scenario_file(tmp_path, 'crash', extends='paper_baseline', duration_s=2.0,
                         follower={'printed_potential_sign': True})
    expected = oracle(path)
    assert expected.collision and expected.collision_follower == 1
    child = process_group.start('strict', PLATOON + [
        'run', str(path), '--composed', '--strict', '--run-dir', str(tmp_path / 'strict')])
    assert child.wait(RUN_TIMEOUT_S) == 1, child.output_tail(40)
    assert f'collision            True (follower 1 at t = {expected.collision_time_s:.3f} s)' \
        in child.stdout()
    # the summary's first line says the run stopped early, when and why
    assert (f'(stopped at {expected.t[-1]:g} s of 2 s: follower 1 collided at t = '
            f'{expected.collision_time_s:.3f} s)') in child.stdout(), child.output_tail(40)
    assert (f'platoon run: error: follower 1 collided at t = {expected.collision_time_s:.3f} s '
            '(--strict)') in child.stderr(), child.output_tail(40)


def test_composed_gives_the_same_lockstep_result(process_group, tmp_path):
    path = scenario_file(tmp_path, 'delay_2s', extends='paper_delay', duration_s=2.0)
    _, separate = platoon_run(process_group, tmp_path, 'separate', path)
    _, composed = platoon_run(process_group, tmp_path, 'composed', path, '--composed')
    assert np.array_equal(separate['y'], composed['y'])
    assert np.array_equal(separate['u'], composed['u'], equal_nan=True)


@pytest.mark.realtime
def test_realtime_baseline_runs_without_collision(process_group, tmp_path, rclpy_context):
    from diagnostic_msgs.msg import DiagnosticArray
    from platoon_ros.nodes import interfaces as ifc
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    path = scenario_file(tmp_path, 'baseline_rt', extends='paper_baseline', duration_s=6.0)
    links, vehicles = {}, {}
    node = Node('diagnostics_listener', context=rclpy_context)

    def keep(msg):
        for status in msg.status:
            for kept, prefix in ((links, 'platoon/link_'), (vehicles, 'platoon/vehicle_')):
                if status.name.startswith(prefix):
                    kept[status.name] = {kv.key: kv.value for kv in status.values}
    node.create_subscription(DiagnosticArray, ifc.DIAGNOSTICS, keep, ifc.DIAGNOSTICS_QOS)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)

    # At the pace this machine holds (test.machine.graph_pace: --pace auto's lockstep calibration,
    # once per test process), insisted on; the runs at --pace auto itself, the chosen pace
    # printed, are test/cli/test_run_pace.py's (extended tier: their warm-ups cost 20-60 s each).
    pace = graph_pace()

    def start(attempt):
        links.clear()
        vehicles.clear()
        name = _attempt_name('realtime', attempt)
        return start_run(process_group, tmp_path / name, name, path,
                         ['--mode', 'realtime', '--pace', f'{pace:g}', '--force-pace'])

    def wait(child):
        # Its wall time is the machine's.
        wait_until(lambda: child.popen.poll() is not None, scaled(RUN_TIMEOUT_S),
                   'the realtime run to end', step=lambda: executor.spin_once(timeout_sec=0.05))
    try:
        child, attempt = unless_invalid(start, wait)
    finally:
        executor.shutdown()
        node.destroy_node()
    run_dir = tmp_path / _attempt_name('realtime', attempt)
    assert child.popen.returncode == 0, child.output_tail(40)
    summary = json.loads((run_dir / 'summary.json').read_text())
    assert summary['collision'] is False and summary['min_gap_m'] > 0.0
    verdict = summary['pace']
    assert verdict['pace'] == pace and not verdict['invalid'], verdict
    assert verdict['tick_real_time_factor'] == pytest.approx(pace, rel=0.01), 'on its grid'
    # The plant's record is in the run's simulated time, at the pace of the wall clock.
    sim = plant_record(run_dir, path).truth.wall_s
    assert sim[-1] - sim[0] >= 6.0 - 0.05
    assert np.median(np.diff(sim)) == pytest.approx(0.01, abs=0.002)
    # Achieved relay delays (configured 0 s for paper_baseline) at p99, as each relay measured
    # them.
    assert sorted(links) == [f'platoon/link_{k - 1}_{k}' for k in range(1, 6)]
    for name, values in links.items():
        assert float(values['delay_p99_s']) <= 0.002, (name, values)
    # Each vehicle counts its readings' slip from 0.5 s (50 periods) after its start: a start's
    # first callbacks are not the machine losing the pace (core.pacing.SLIP_SETTLE_S). A reading
    # lost on the way is not counted either.
    assert sorted(vehicles) == [f'platoon/vehicle_{k}' for k in range(6)]
    for name, values in vehicles.items():
        from_settle = int(values['period']) - 50
        assert from_settle - 5 <= int(values['slip_events']) <= from_settle, (name, values)


def test_the_launcher_stops_every_node_on_sigint_and_sigterm(process_group, tmp_path):
    for signum in (signal.SIGINT, signal.SIGTERM):
        run_dir = tmp_path / f'stopped_{signum.name}'
        child = process_group.start(
            f'launcher_{signum.name}', PLATOON +
            ['run', 'paper_delay', '--run-dir', str(run_dir)])
        wait_until(lambda: _started(run_dir), 60.0, 'the plant to start the run')
        nodes = _node_pids(run_dir)
        assert len(nodes) == 12
        os.kill(child.pid, signum)
        child.wait(15.0)
        assert child.popen.returncode != 0
        wait_until(lambda: not _node_pids(run_dir), 10.0, 'every node of the run to exit')


def _started(run_dir):
    log = run_dir / 'logs' / 'plant.log'
    return log.exists() and 'run starts' in log.read_text(errors='replace')


def _node_pids(run_dir):
    """Return the PIDs of node processes whose command line names the run directory."""
    return processes_whose_command(lambda args: any('platoon_ros.nodes' in a for a in args)
                                   and any(str(run_dir) in a for a in args))
