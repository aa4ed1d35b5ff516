"""Player options in one process: topic selection, remapping, start offset, rate and loop."""
from test.bag.samples import PERIOD_NS, write_sample_bag
from test.cli.platoon_bags import write_simulated_bag
from test.core.scenarios import SCENARIO_DIR
from test.procs import wait_until
import threading
import time

from platoon_ros.bag.player import Player
from platoon_ros.bag.reader import BagReader
from platoon_ros.nodes import interfaces as ifc
import pytest
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from std_msgs.msg import String
import yaml

PER_TOPIC = 20  # 120 messages 1 ms apart


def subscribe(context, topic: str):
    """Return a node receiving ``topic`` (std_msgs/String) in a background executor thread."""
    node = Node('listener', context=context)
    received = []
    node.create_subscription(String, topic, lambda msg: received.append(msg.data),
                             QoSProfile(depth=1000))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def spin() -> None:
        try:
            executor.spin()
        except ExternalShutdownException:  # the loop test shuts the context down
            pass

    threading.Thread(target=spin, daemon=True).start()
    return node, executor, received


def test_selected_remapped_offset_topic(rclpy_context, tmp_path):
    write_sample_bag(tmp_path / 'bag', PER_TOPIC)
    bag = BagReader(tmp_path / 'bag')
    listener, executor, received = subscribe(rclpy_context, '/replay/chatter')
    node = Node('player', context=rclpy_context)
    try:
        offset_s = 30 * PERIOD_NS / 1e9  # skips the first 30 ms: the first 5 rounds of 6 topics
        player = Player(node, bag, rate=2.0, topics=['/chatter'], start_offset_s=offset_s,
                        remap={'/chatter': '/replay/chatter'})
        assert player.wait_for_subscribers(10)
        stats = player.play()
        player.close()
        skipped = 5
        assert stats.published == stats.per_topic['/replay/chatter'] == PER_TOPIC - skipped
        expected = [m.data for m in bag.messages(['/chatter'])][skipped:]
        wait_until(lambda: len(received) == len(expected), 10, 'the replayed /chatter messages')
        assert received == [f'message {i}: ' + 'x' * (i % 50) for i in range(skipped, PER_TOPIC)]
        assert stats.max_lateness_s < 0.5
    finally:
        executor.shutdown()
        listener.destroy_node()
        node.destroy_node()


def test_loop_replays_until_shutdown(rclpy_context, tmp_path):
    write_sample_bag(tmp_path / 'bag', PER_TOPIC)
    bag = BagReader(tmp_path / 'bag')
    listener, executor, received = subscribe(rclpy_context, '/chatter')
    node = Node('player', context=rclpy_context)
    try:
        player = Player(node, bag, rate=4.0, topics=['/chatter'], loop=True)
        assert player.wait_for_subscribers(10)
        stopper = threading.Thread(target=lambda: (
            wait_until(lambda: len(received) >= 3 * PER_TOPIC, 20, 'three passes'),
            rclpy_context.try_shutdown()), daemon=True)
        stopper.start()
        stats = player.play()  # returns once the context is shut down
        player.close()
        assert stats.loops >= 2
        assert received[:PER_TOPIC] == received[PER_TOPIC:2 * PER_TOPIC]
    finally:
        executor.shutdown()
        listener.destroy_node()
        node.destroy_node()


@pytest.mark.slow
@pytest.mark.realtime
def test_a_lockstep_bag_plays_at_rate_1_in_its_simulated_duration(rclpy_context, tmp_path):
    """
    Play a 40 s lockstep bag of paper_delay at rate 1: it takes 40 s, +- 2 %.

    The bag has the log times the recorder gives a lockstep run (sim time;
    test/cli/test_recorded_run.py checks them on a real run): it spans 0 to 40 s. Its /clock is
    played, with no graph listening.
    """
    duration_ns = 40_000_000_000
    write_simulated_bag(tmp_path / 'bag', SCENARIO_DIR / 'paper_delay.yaml', duration_ns / 1e9,
                        vehicles=False)
    bag = BagReader(tmp_path / 'bag')
    times = [message.log_time_ns for message in bag.messages()]
    assert (times[0], times[-1]) == (0, duration_ns)
    metadata = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())
    info = metadata['rosbag2_bagfile_information']
    assert info['starting_time']['nanoseconds_since_epoch'] == 0
    assert info['duration']['nanoseconds'] == duration_ns
    node = Node('player', context=rclpy_context)
    try:
        player = Player(node, bag, rate=1.0, topics=[ifc.CLOCK])
        started = time.monotonic()
        stats = player.play()
        played_s = time.monotonic() - started
        player.close()
    finally:
        node.destroy_node()
    assert stats.published == 4_001
    assert played_s == pytest.approx(duration_ns / 1e9, rel=0.02)
