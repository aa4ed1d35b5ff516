"""
A vehicle node killed mid-run and restarted with ``platoon rejoin``.

The plant's watchdog brakes it, its follower degrades, nobody collides, the bag stays intact, the
restarted node rejoins the running platoon and leaves within 2 s of the run's end.
"""
import json
import os
import re
import signal
from test.cli.test_run_graph import plant_record, PLATOON, scenario_file
from test.machine import graph_pace, scaled
from test.procs import session_niceness, wait_until
import time

import numpy as np
from platoon_ros.bag.decode import decode
from platoon_ros.bag.reader import BagReader
from platoon_ros.graph.exit_status import ExitStatus
from platoon_ros.nodes import interfaces as ifc
import pytest

pytestmark = pytest.mark.slow

#: Simulated time (s) of the kill, of the deliberate outage (vehicle 3 stays dead), and of the run
#: after the restarted node has joined. The run starts at equilibrium: the kill needs only the
#: start behind it (its slip settle, 0.5 s), and each simulated second costs 1 / pace of wall time.
KILL_AT_S = 2.0
DOWN_S = 2.0
AFTER_JOIN_S = 2.0
VICTIM = 3
#: A restarted node needs about 6 s of wall time to join on the reference machine (its process,
#: then discovery of the running graph); it is given three times that, on this machine's speed.
JOIN_S = 6.0


def process_of(params_file):
    """``(pid, argv, environment)`` of the process started with ``params_file`` (from /proc)."""
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/cmdline', 'rb') as f:
                argv = f.read().decode(errors='replace').split('\0')[:-1]
            if str(params_file) not in argv:
                continue
            with open(f'/proc/{entry}/environ', 'rb') as f:
                env = dict(
                    item.split('=', 1) for item in f.read().decode(errors='replace').split('\0')
                    if '=' in item)
        except OSError:
            continue
        return int(entry), argv, env
    raise AssertionError(f'no process runs with {params_file}')


def _gone(pid):
    """
    Return whether process ``pid`` has exited (a zombie counts as gone).

    Whether process ``pid`` has exited (a zombie its parent has not reaped yet counts as gone).
    """
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().rsplit(')', 1)[1].split()[0] == 'Z'
    except OSError:
        return True


def statuses(bag, name):
    """``(stamp s, values)`` of every /diagnostics status ``name`` in the bag."""
    found = []
    for message in BagReader(bag).messages([ifc.DIAGNOSTICS]):
        msg = decode(message)
        for status in msg.status:
            if status.name == name:
                found.append((ifc.stamp_ns(msg.header.stamp) * 1e-9, {
                    kv.key: kv.value
                    for kv in status.values
                }))
    return found


@pytest.mark.realtime
def test_a_killed_vehicle_is_braked_its_follower_degrades_and_the_restarted_node_rejoins(
        process_group, tmp_path):
    # Paced at half what this machine holds for the plan: the restarted node's process start and
    # discovery mid-run are load beyond the plan's (at the full pace, 1.1 % of vehicle 5's readings
    # came late: INVALID). The run lasts until well after the rejoin, whose wall time is the
    # machine's (simulated time: pace times wall time).
    pace = graph_pace() / 2
    duration_s = KILL_AT_S + DOWN_S + pace * scaled(JOIN_S) + AFTER_JOIN_S
    # From equilibrium: the start's transient (2 m gaps) is not what this test is about.
    path = scenario_file(tmp_path, 'kill', extends='paper_baseline', duration_s=duration_s,
                         vehicles={'initial_gap_m': 'equilibrium'})
    run_dir, bag = tmp_path / 'run', tmp_path / 'bag'
    run = process_group.start(
        'run', PLATOON + [
            'run',
            str(path), '--mode', 'realtime', '--run-dir',
            str(run_dir), '--json',
            str(run_dir / 'summary.json'), '--record',
            str(bag), '--strict', '--pace', str(pace), '--force-pace'
        ])
    plant_log = run_dir / 'logs' / 'plant.log'
    wait_until(lambda: plant_log.exists() and 'run starts' in plant_log.read_text(),
               scaled(120.0), f'the run to start\n{run.output_tail()}')
    started = time.monotonic()
    wait_until(lambda: time.monotonic() - started >= KILL_AT_S / pace, KILL_AT_S / pace + 1.0,
               'the time to kill vehicle 3')
    pid, _, _ = process_of(run_dir / 'params' / f'vehicle_{VICTIM}.vehicle.yaml')
    # platoon run gave the node's session its own niceness, the test's (launcher.share_niceness).
    assert session_niceness(pid) in (os.getpriority(os.PRIO_PROCESS, 0), None)
    os.kill(pid, signal.SIGKILL)
    killed_s = time.time()
    time.sleep(DOWN_S / pace)  # vehicle 3 stays dead
    # README's restart: one command.
    restarted = process_group.start(
        'vehicle_3_restarted',
        PLATOON + ['rejoin', str(run_dir), f'vehicle_{VICTIM}.vehicle'])
    wait_until(lambda: 'joining the running platoon' in restarted.stderr() + restarted.stdout(),
               3 * scaled(JOIN_S), f'the restarted vehicle to join\n{restarted.output_tail()}')
    # The restarted node leaves by itself within 2 s of the run's end (the plant's exit ends it).
    plant_pid, _, _ = process_of(run_dir / 'params' / 'plant.yaml')
    wait_until(lambda: _gone(plant_pid), duration_s / pace + scaled(60.0),
               f'the plant to end the run\n{run.output_tail()}')
    ended_s = time.monotonic()
    wait_until(lambda: not restarted.running(), 10.0,
               f'the restarted vehicle to leave\n{restarted.output_tail()}')
    assert time.monotonic() - ended_s < 2.0
    assert restarted.popen.returncode == 0 and 'ended; leaving' in restarted.stderr(
    ), restarted.output_tail()
    # The run went on, and says that it degraded: --strict makes that exit status 1. Or, on a
    # loaded machine, it says that it slipped (INVALID, exit status 5, which comes first): the
    # restart's process start and discovery are load beyond the plan's, and beside the other
    # pytest worker the followers' readings came late in a few % of the periods around it even at
    # half the calibrated pace. That is the machine's, and said so; what this test is about (the
    # watchdog, the follower's modes, the rejoin) is checked below either way.
    status = run.wait(60.0)
    assert status in (ExitStatus.CHECK_FAILED, ExitStatus.INVALID), run.output_tail(40)
    said = ('platoon run: error: the run degraded (--strict)' if status == ExitStatus.CHECK_FAILED
            else 'platoon run: error: INVALID: the machine did not hold pace')
    assert said in run.stderr(), run.output_tail(40)
    health = [line for line in run.stdout().splitlines() if line.startswith('health: ')]
    assert len(health) == 1 and health[0].startswith('health: DEGRADED: '), health
    assert re.search(rf'\d+ periods braked by the watchdog \(vehicles \[[^]]*\b{VICTIM}\b',
                     health[0]), health
    assert f'node vehicle_{VICTIM}.vehicle exited with status -9; the run goes on' in run.stderr()
    assert 'Traceback' not in restarted.stderr()

    summary = json.loads((run_dir / 'summary.json').read_text())
    assert summary['health']['degraded'] and summary['health']['watchdog_braked_by_vehicle'].get(
        str(VICTIM), 0) > 0
    assert summary['collision'] is False and summary['min_gap_m'] > 0.0, summary
    record = plant_record(run_dir, path)
    silent_periods = record.per_vehicle('silent_periods')
    # Vehicle 3 was silent for most of its down time; others at most briefly (a loaded machine).
    others = np.delete(silent_periods, VICTIM)
    assert silent_periods[VICTIM] > 0.5 * DOWN_S / 0.01 and \
        others.max() < 0.25 * silent_periods[VICTIM], \
        silent_periods

    # The bag is intact: every message decodes, the counts are metadata.yaml's.
    reader = BagReader(bag)
    assert not reader.truncated and reader.metadata is not None
    for message in reader.messages():
        decode(message)
    # The plant said vehicle 3 went silent and came back.
    plant = [
        values['silent'] for _, values in statuses(bag, 'platoon/plant') if 'silent' in values
    ]
    assert f'[{VICTIM}]' in plant and plant[-1] == '[]', plant
    # Its follower degraded (held, then autonomous) and was cooperative again after the restart.
    modes = [values['mode'] for _, values in statuses(bag, f'platoon/vehicle_{VICTIM + 1}')]
    assert 'autonomous' in modes, modes
    assert 'cooperative' in modes[len(modes) - modes[::-1].index('autonomous'):], modes
    # The restarted node published controls again, for periods after its restart.
    stamps = [
        ifc.stamp_ns(decode(m).header.stamp)
        for m in reader.messages([f'/vehicle_{VICTIM}/control'])
    ]
    t0_ns = min(stamps)
    periods = sorted({(s - t0_ns) // 10_000_000 for s in stamps})
    # The plant's record is in simulated time (a paced run): the kill and the restart in it.
    sim_s = record.truth.wall_s

    def simulated(wall_s):
        return t0_ns * 1e-9 + (wall_s - t0_ns * 1e-9) * pace
    killed_sim_s, restart_sim_s = simulated(killed_s), simulated(killed_s + DOWN_S / pace)
    restart_period = int(np.searchsorted(sim_s, restart_sim_s))
    assert periods[-1] > restart_period + 100, (periods[-1], restart_period)
    # And in between it published nothing: it was dead. (By the plant's log times: a period late
    # on a loaded machine is logged when it was published.)
    dead = [p for p in periods
            if killed_sim_s + 0.1 < sim_s[min(p, len(sim_s) - 1)] < restart_sim_s - 0.1]
    assert not dead, dead[:10]
