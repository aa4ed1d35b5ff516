"""
Every node of the graph exits within 2 s of SIGINT or SIGTERM.

Also while it waits for input that never comes (a follower without a predecessor, a plant without
vehicles); and every node executable ends cleanly on two SIGINTs 10 ms apart (a terminal's Ctrl-C
to the process group, then ``ros2 launch`` forwarding its own), while it starts and while it runs,
also a whole realtime graph mid-run (delivery threads, timers, the recorder): no traceback, no
FATAL line, nothing published into a context that is gone.
"""
from dataclasses import asdict
import json
import os
import signal
import subprocess
import sys
from test.machine import scaled
from test.procs import wait_until
import time

from geometry_msgs.msg import AccelStamped
from platoon_ros.graph.plan import node_plan
from platoon_ros.graph.scenarios import load
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

pytestmark = pytest.mark.slow

NODES = {
    'follower': ('platoon_ros.nodes.vehicle', ['-r', '__ns:=/vehicle_1', '-p',
                                               'index:=1'], '/vehicle_1/model'),
    'leader': ('platoon_ros.nodes.vehicle', ['-r', '__ns:=/vehicle_0', '-p',
                                             'index:=0'], '/vehicle_0/model'),
    'plant': ('platoon_ros.nodes.plant', ['-p', 'vehicle_count:=3'], '/vehicle_2/gap'),
}


def topic_has_publisher(context, topic):
    graph_condition(context, lambda node: node.count_publishers(topic) > 0,
                    f'a publisher on {topic}')


def graph_condition(context, condition, what, timeout_s=30.0):
    """Wait until ``condition(node)`` holds for a probe node on the test's domain."""
    node = Node('shutdown_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        wait_until(lambda: condition(node), timeout_s, what,
                   step=lambda: executor.spin_once(timeout_sec=0.01))
    finally:
        executor.shutdown()
        node.destroy_node()


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
@pytest.mark.parametrize('which', sorted(NODES))
def test_node_exits_within_2_s_of_the_signal_while_waiting(which, signum, process_group,
                                                           rclpy_context):
    module, ros_args, topic = NODES[which]
    child = process_group.start(which, [sys.executable, '-m', module, '--ros-args', *ros_args])
    topic_has_publisher(rclpy_context, topic)
    sent = time.monotonic()
    child.send_signal(signum)
    # 2 s on the reference machine (test.machine.scaled: this machine's speed)
    child.wait(scaled(5.0))
    assert time.monotonic() - sent < scaled(2.0), \
        f'{which} took too long to exit:\n{child.output_tail()}'
    assert child.popen.returncode in (0, -signum), child.output_tail()
    assert 'Traceback' not in child.stderr()


@pytest.mark.parametrize('argv,words', [
    (['platoon_ros.nodes.vehicle', '-p', 'mode:=fast'
      ], "parameter mode: expected one of ['lockstep', 'realtime']"),
    (['platoon_ros.nodes.vehicle', '-p', 'theta_s:=0.015'
      ], 'parameter theta_s: expected a whole number'),
    (['platoon_ros.nodes.vehicle', '-p', 'index:=0', '-p', 'leader.profile:=zigzag'
      ], 'parameter leader.profile'),
    (['platoon_ros.nodes.vehicle', '-p', 'beta:=-3.0'], 'parameter beta'),
    (['platoon_ros.nodes.plant', '-p', 'vehicle_count:=3', '-p', 'drag:=[0.4, 0.5]'
      ], 'parameter drag: expected 3 values'),
    (['platoon_ros.nodes.plant', '-p', 'initial_gaps_m:=[2.0, -1.0]', '-p', 'vehicle_count:=3'
      ], 'parameter initial_gaps_m: expected values > 0'),
    (['platoon_ros.nodes.plant', '-p', 'u_min_mps2:=5.0', '-p', 'u_max_mps2:=1.0'
      ], 'parameter u_min_mps2'),
])
def test_bad_parameters_exit_2_naming_the_parameter(argv, words, process_group):
    module, *params = argv
    child = process_group.start('bad', [sys.executable, '-m', module, '--ros-args', *params])
    child.wait(20.0)
    assert child.popen.returncode == 2, child.output_tail()
    assert words in child.stderr() and 'Traceback' not in child.stderr()


#: Every node executable: (command after the interpreter, the node name that shows in the graph
#: first, a topic it publishes once it runs).
EXECUTABLES = {
    'vehicle': ([
        '-m', 'platoon_ros.nodes.vehicle', '--ros-args', '-r', '__ns:=/vehicle_1', '-p', 'index:=1'
    ], 'vehicle', '/vehicle_1/model'),
    'plant': (['-m', 'platoon_ros.nodes.plant', '--ros-args', '-p',
               'vehicle_count:=3'], 'plant', '/vehicle_2/gap'),
    'delay_relay': ([
        '-m', 'platoon_ros.nodes.delay_relay', '--ros-args', '-r', '__ns:=/vehicle_1', '-p',
        'mode:=lockstep'
    ], 'delay_relay', '/diagnostics'),
    'recorder': (['-m', 'platoon_ros.nodes.recorder', '--ros-args', '-p',
                  'output_dir:={tmp}/bag'], 'recorder', '/rosout'),
    'composed': (['-m', 'platoon_ros.nodes.composed', '{tmp}/plan.json'], 'plant', '/clock'),
}


@pytest.mark.parametrize('moment', ['starting', 'running'])
@pytest.mark.parametrize('which', sorted(EXECUTABLES))
def test_two_sigints_10_ms_apart_end_every_executable_cleanly(which, moment, process_group,
                                                              rclpy_context, tmp_path):
    """
    Check that two SIGINTs 10 ms apart end every executable cleanly.

    Starting: as soon as the node is in the graph (its parameters, publishers and subscriptions are
    being made); running: once it publishes (the composed plan runs paper_baseline in lockstep).
    """
    argv, node_name, topic = EXECUTABLES[which]
    plan = node_plan(load('paper_baseline'), 'lockstep')
    (tmp_path / 'plan.json').write_text(json.dumps([asdict(spec) for spec in plan]))
    child = process_group.start(which,
                                [sys.executable] + [arg.format(tmp=tmp_path) for arg in argv])
    if moment == 'starting':
        graph_condition(rclpy_context, lambda node: node_name in node.get_node_names(),
                        f'{which} in the graph')
    else:
        graph_condition(rclpy_context, lambda node: any(
            info.node_name == node_name for info in node.get_publishers_info_by_topic(topic)),
            f'{which} publishing {topic}')
    child.send_signal(signal.SIGINT)
    # the stimulus: launch forwards the second SIGINT milliseconds after the first
    time.sleep(0.01)
    child.send_signal(signal.SIGINT)
    assert child.wait(10.0) == 0, child.output_tail()
    output = child.stderr() + child.stdout()
    assert 'Traceback' not in output and 'KeyboardInterrupt' not in output, child.output_tail()


#: What no node may print on its way out: a traceback, an executor's FATAL log, a publish into a
#: context that is gone (delay_relay's delivery thread, the plant's tick before the ordered
#: shutdown).
UNCLEAN = ('Traceback', 'FATAL', 'KeyboardInterrupt', 'context is invalid')


# OPEN: once in a fresh clone's make test (2026-12-22, after many clean runs) vehicle 0's process
# ended by the bounded teardown's hard exit (nodes/shutdown.py, status 1): rclpy's destroy_node
# hung in Fast DDS holding the interpreter lock, as the run monitor's destroy_publisher did the
# same day (docs/performance.md, "Stalls"); a middleware hang, not the signals' handling. Hence
# one rerun.
@pytest.mark.flaky(reruns=1)
@pytest.mark.parametrize('containers', [0, 1], ids=['per_node', 'composed'])
def test_two_sigints_10_ms_apart_end_a_running_realtime_graph_cleanly(containers, ros_domain,
                                                                      rclpy_context, tmp_path):
    """
    Check a realtime graph, mid-run, after two SIGINTs 10 ms apart to every process group.

    A delayed link (0.2 s, so that the relays' delivery threads hold messages) and a recorder:
    every executable (plant, vehicle, delay_relay, recorder; or all of them in one container)
    exits 0 and prints nothing unclean.
    """
    from platoon_ros.cli.check import harness_scenarios
    from platoon_ros.graph.launcher import Launcher
    from platoon_ros.graph.plan import recorder_spec
    from platoon_ros.graph.ros_env import ros_environment
    scenario = harness_scenarios(['constant_delay'], 120.0)[0][2]
    plan = node_plan(scenario, 'realtime')
    launcher = Launcher(plan, ros_environment(ros_domain), tmp_path / 'run', containers=containers,
                        recorder=recorder_spec(tmp_path / 'bag', 'realtime'))
    with launcher:
        relayed = []
        node = Node('shutdown_probe', context=rclpy_context)
        node.create_subscription(AccelStamped, '/vehicle_3/predecessor_control',
                                 relayed.append, 200)
        executor = SingleThreadedExecutor(context=rclpy_context)
        executor.add_node(node)
        try:
            # a second of relayed controls: the run is going, the relays' threads deliver
            wait_until(lambda: len(relayed) >= 100 or launcher.check_alive(), 180.0,
                       'controls relayed to vehicle 3',
                       step=lambda: executor.spin_once(timeout_sec=0.01))
        finally:
            executor.shutdown()
            node.destroy_node()
        processes = dict(launcher.processes)
        for proc in processes.values():
            os.killpg(proc.pid, signal.SIGINT)
        # the stimulus: launch forwards the second SIGINT milliseconds after the first
        time.sleep(0.01)
        for proc in processes.values():
            os.killpg(proc.pid, signal.SIGINT)
        codes = {}
        for name, proc in processes.items():
            try:
                codes[name] = proc.wait(30.0)
            except subprocess.TimeoutExpired:
                codes[name] = None
    logs = {name: launcher.log_tail(name, lines=10_000) for name in processes}
    assert codes == dict.fromkeys(processes, 0), {
        name: logs[name][-2000:] for name, code in codes.items() if code != 0}
    unclean = {name: [line for line in log.splitlines() if any(w in line for w in UNCLEAN)]
               for name, log in logs.items()}
    assert not any(unclean.values()), unclean
