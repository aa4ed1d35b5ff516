"""platoon_ros.nodes.spin: delivery over real DDS, shutdown on signals and on request, --help."""
import signal
from test.procs import SPIN_PROBE, wait_until
import threading
import time

from platoon_ros.nodes.spin import parse_node_args, request_shutdown, spin
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Int64

EXIT_BUDGET_S = 2.0  # a node must be gone this long after SIGINT or SIGTERM
DISCOVERY_TIMEOUT_S = 15.0  # a child starting and being discovered, on a busy 2-core machine


class Listener:
    """A node in the test process that records ``count`` and ``pong`` and publishes ``ping``."""

    def __init__(self, context) -> None:
        self.node = Node('listener', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.counts: list[int] = []
        self.pongs: list[int] = []
        self.node.create_subscription(Int64, 'count', lambda m: self.counts.append(m.data), 10)
        self.node.create_subscription(Int64, 'pong', lambda m: self.pongs.append(m.data), 10)
        self.ping = self.node.create_publisher(Int64, 'ping', 10)

    def spin_once(self) -> None:
        self.executor.spin_once(timeout_sec=0.02)

    def destroy(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture
def listener(rclpy_context):
    listener = Listener(rclpy_context)
    yield listener
    listener.destroy()


def start_probe(process_group, name, **parameters):
    """Start test/spin_probe.py with the given ROS parameters."""
    ros_args = [arg for key, value in parameters.items() for arg in ('-p', f'{key}:={value}')]
    return process_group.start_python(name, str(SPIN_PROBE), '--ros-args', *ros_args)


@pytest.mark.slow
@pytest.mark.parametrize('executor', ['events', 'single_threaded'])
def test_child_delivers_and_receives_over_dds(process_group, listener, executor):
    probe = start_probe(process_group, 'probe', executor=executor)
    wait_until(lambda: len(listener.counts) >= 20, DISCOVERY_TIMEOUT_S,
               f'20 counts from the probe\n{probe.output_tail()}', step=listener.spin_once)
    assert listener.counts == sorted(set(listener.counts)), 'counts reordered or duplicated'

    wait_until(lambda: listener.ping.get_subscription_count() > 0, DISCOVERY_TIMEOUT_S,
               'the probe subscribing to ping', step=listener.spin_once)
    for value in range(1000, 1010):
        listener.ping.publish(Int64(data=value))
        wait_until(lambda: value in listener.pongs, 5.0, f'the echo of ping {value}',
                   step=listener.spin_once)
    assert listener.pongs == list(range(1000, 1010))
    assert process_group.stop(probe) == 0, probe.output_tail()


def _exit_time_after(child, signum) -> float:
    sent_at = time.monotonic()
    child.send_signal(signum)
    returncode = child.wait(EXIT_BUDGET_S)
    elapsed_s = time.monotonic() - sent_at
    assert returncode == 0, f'exit status {returncode}\n{child.output_tail()}'
    assert 'spin returned' in child.stdout(), child.output_tail()
    return elapsed_s


@pytest.mark.slow
@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_idle_node_exits_promptly_on_signal(process_group, signum):
    # No publisher, no subscriber on the domain: nothing ever arrives.
    probe = start_probe(process_group, 'probe', publish_period_s=0.0)
    wait_until(lambda: 'spinning' in probe.stdout(), DISCOVERY_TIMEOUT_S,
               f'the probe spinning\n{probe.output_tail()}')
    assert _exit_time_after(probe, signum) < EXIT_BUDGET_S


@pytest.mark.slow
@pytest.mark.parametrize('executor', ['events', 'single_threaded'])
@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_node_with_blocked_callback_exits_promptly_on_signal(process_group, signum, executor):
    probe = start_probe(process_group, 'probe', executor=executor, block_after=3)
    wait_until(lambda: 'blocking' in probe.stdout(), DISCOVERY_TIMEOUT_S,
               f'the probe blocking in its callback\n{probe.output_tail()}')
    assert _exit_time_after(probe, signum) < EXIT_BUDGET_S


@pytest.mark.slow
def test_request_shutdown_from_a_callback_ends_the_run(process_group):
    probe = start_probe(process_group, 'probe', publish_period_s=0.01, stop_after=5)
    assert probe.wait(DISCOVERY_TIMEOUT_S) == 0, probe.output_tail()
    assert 'spin returned' in probe.stdout(), probe.output_tail()


def test_spin_in_a_thread_returns_on_request_shutdown_and_keeps_signal_handlers(rclpy_context):
    handlers = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
    node = Node('spun_in_thread', context=rclpy_context)
    spinning = threading.Event()
    node.create_timer(0.01, spinning.set)
    try:
        spinner = threading.Thread(target=spin, args=(node,), daemon=True)
        spinner.start()
        assert spinning.wait(timeout=5.0), 'no timer callback within 5 s of spin()'
        request_shutdown(rclpy_context)
        spinner.join(timeout=2.0)
        assert not spinner.is_alive(), 'spin() still running 2 s after request_shutdown()'
        assert not rclpy_context.ok()
    finally:
        node.destroy_node()
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == handlers


def test_spin_in_main_thread_restores_signal_handlers(rclpy_context):
    handlers = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
    rclpy_options = rclpy.signals.get_current_signal_handlers_options()
    node = Node('spun_in_main', context=rclpy_context)
    seen_during_spin = []

    def end_run():
        seen_during_spin.append(signal.getsignal(signal.SIGTERM))
        request_shutdown(rclpy_context)

    try:
        node.create_timer(0.05, end_run)
        spin(node)
    finally:
        node.destroy_node()
    assert seen_during_spin and seen_during_spin[0] not in handlers  # spin's own handler
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == handlers
    assert rclpy.signals.get_current_signal_handlers_options() == rclpy_options


def test_spin_rejects_no_nodes_and_mixed_contexts(rclpy_context):
    with pytest.raises(ValueError, match='at least one node'):
        spin([])
    other = rclpy.Context()
    rclpy.init(context=other, domain_id=rclpy_context.get_domain_id())
    first = Node('first', context=rclpy_context)
    second = Node('second', context=other)
    try:
        with pytest.raises(ValueError, match='share one context'):
            spin([first, second])
    finally:
        first.destroy_node()
        second.destroy_node()
        other.try_shutdown()


def test_parse_node_args_help_exits_zero(capsys):
    with pytest.raises(SystemExit) as exit_info:
        parse_node_args('Relays messages with a delay.', ['relay_node', '--help'])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    assert 'usage: relay_node' in out
    assert 'Relays messages with a delay.' in out
    assert '--ros-args' in out


def test_parse_node_args_ignores_ros_args_and_rejects_others(capsys):
    parse_node_args('d', ['node', '--ros-args', '-r', '__ns:=/vehicle_1', '-p', 'gain:=2.0'])
    with pytest.raises(SystemExit) as exit_info:
        parse_node_args('d', ['node', '--gain', '2.0'])
    assert exit_info.value.code == 2
    assert 'unrecognized arguments: --gain 2.0' in capsys.readouterr().err


@pytest.mark.parametrize(('argv', 'code', 'says'), [
    (['composed', '--help'], 0, 'Usage: composed PLAN.json'),
    (['composed'], 2, 'composed: expected the plan file (JSON) as the first argument'),
])
def test_the_container_explains_its_usage_without_a_traceback(capsys, argv, code, says):
    from platoon_ros.nodes import composed
    with pytest.raises(SystemExit) as exit_info:
        composed.main(argv)
    assert exit_info.value.code == code
    assert says in ''.join(capsys.readouterr())
