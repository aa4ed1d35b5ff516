"""
Republish a bag's serialized messages with their recorded timing, optionally with /clock.

Message ``i`` is published at ``start + (t_i - t_0 - offset) / rate`` on the monotonic clock,
where ``t_i`` is its log time, ``t_0`` the bag's first and ``start`` the time the first message at
or after ``t_0 + offset`` is read (what comes before the offset is skipped unread, by the chunk
index, so the offset costs no timing); each topic gets a publisher of its
recorded type with the QoS its publishers offered
(:func:`platoon_ros.bag.ros_qos.playback_qos`). With ``clock_hz`` the player also publishes
``rosgraph_msgs/Clock`` on ``/clock`` at that rate (wall time), carrying the bag time of the
playback position, so that ``use_sim_time`` nodes follow the replay; recorded ``/clock``
messages are then not replayed. The player runs in the calling thread, needs no executor, and
stops at the end of the bag (or loops), or within :data:`MAX_SLEEP_S` of its context's shutdown.
"""
from collections.abc import Callable
from dataclasses import dataclass, field
import time

from platoon_ros.bag import ros_qos
from platoon_ros.bag.decode import message_class
from platoon_ros.bag.errors import BagError
from platoon_ros.bag.reader import BagReader
import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

#: Longest single sleep (s): bounds how late the player notices a shutdown.
MAX_SLEEP_S = 0.05
#: The last part of a wait (s) is spent polling the clock instead of sleeping, for sub-0.1 ms
#: publish times; at most this much CPU time per message.
SPIN_WAIT_S = 0.0002
#: How far behind its schedule a message may be published (s, wall) before the player says, while
#: it plays, that the machine cannot keep the rate (``on_behind``).
BEHIND_S = 0.5
CLOCK_TOPIC = '/clock'
# rclpy's TimeSource subscribes to /clock best-effort with depth 1; rosbag2 offers the same.
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


def player_node(name='player', rcl_args=None):
    """
    Initialise rclpy and return a node named ``name`` for a :class:`Player` to publish from.

    The one node of a process that plays a bag (``platoon play``); end it with
    :func:`close_player_node`.

    :param rcl_args: the arguments of ``rclpy.init`` (None: the process's own).
    """
    rclpy.init(args=rcl_args)
    return rclpy.create_node(name)


def close_player_node(node):
    """Destroy a node of :func:`player_node` and shut rclpy down."""
    node.destroy_node()
    rclpy.try_shutdown()


@dataclass
class PlayStats:
    """
    What a :meth:`Player.play` did.

    :param published: messages published (all loops), /clock excluded.
    :param per_topic: messages published per output topic.
    :param clock_ticks: /clock messages published.
    :param loops: passes over the bag that were completed.
    :param max_lateness_s: largest delay of a publish call after its scheduled time (s).
    :param mean_lateness_s: mean of those delays (s).
    """

    published: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)
    clock_ticks: int = 0
    loops: int = 0
    max_lateness_s: float = 0.0
    mean_lateness_s: float = 0.0


class Player:
    """
    Plays one bag through publishers of ``node``.

    :param node: the node that owns the publishers (not spun by the player).
    :param bag: the bag to play.
    :param rate: playback speed factor (> 0); 2 plays twice as fast.
    :param clock_hz: publish /clock at this rate (Hz); 0 does not.
    :param topics: recorded topic names to play; None plays all.
    :param loop: start again at the end, until the context shuts down.
    :param start_offset_s: skip the bag's first seconds (bag time).
    :param remap: output topic name for recorded names, ``{'/from': '/to'}``.
    :param queue_depth: KEEP_LAST depth of the publishers (messages).
    :param on_published: called with no arguments after each message is published (progress);
        None: nothing is called.
    :param on_behind: called once per pass, with the lateness (s, wall) and the message's bag time
        (s after the bag's first message), when a message is published more than
        :data:`BEHIND_S` after its time: the machine does not keep the rate. None: not called.
    :raises BagError: for a bad argument, or a recorded type that cannot be imported.
    """

    def __init__(self, node: Node, bag: BagReader, *, rate: float = 1.0, clock_hz: float = 0.0,
                 topics: list[str] | None = None, loop: bool = False,
                 start_offset_s: float = 0.0, remap: dict[str, str] | None = None,
                 queue_depth: int = 1000, on_published: Callable[[], None] | None = None,
                 on_behind: Callable[[float, float], None] | None = None) -> None:
        if rate <= 0:
            raise BagError(f'rate must be > 0, got {rate}')
        if clock_hz < 0:
            raise BagError(f'clock rate must be >= 0 Hz, got {clock_hz}')
        if start_offset_s < 0:
            raise BagError(f'start offset must be >= 0 s, got {start_offset_s}')
        unknown = sorted(set(topics or ()) - set(bag.topics))
        if unknown:
            raise BagError(f'{bag.path}: has no topics {unknown}; it has {sorted(bag.topics)}')
        self._node = node
        self._bag = bag
        self._rate = rate
        self._clock_period_s = 1.0 / clock_hz if clock_hz else 0.0
        self._loop = loop
        self._start_offset_ns = int(start_offset_s * 1e9)
        remap = remap or {}
        selected = [t for t in bag.topics.values() if topics is None or t.name in topics]
        if clock_hz:
            selected = [t for t in selected if t.name != CLOCK_TOPIC]
        self._topics = [t.name for t in selected]
        self._publishers = {}
        for topic in selected:
            output = remap.get(topic.name, topic.name)
            qos = ros_qos.playback_qos(topic.offered_qos_profiles, queue_depth)
            self._publishers[topic.name] = (
                output, node.create_publisher(message_class(topic.type), output, qos))
        self._clock = node.create_publisher(Clock, CLOCK_TOPIC, CLOCK_QOS) if clock_hz else None
        self._on_published = on_published
        self._on_behind = on_behind
        self._message_count = None

    @property
    def message_count(self) -> int:
        """
        Messages one pass over the bag publishes: those from the start offset on.

        With an offset they are counted once (a read of the bag from the offset).
        """
        if self._message_count is None:
            origin = self._origin()
            if origin is None or not self._start_offset_ns:
                self._message_count = sum(
                    self._bag.topics[name].message_count for name in self._topics)
            else:
                self._message_count = sum(1 for _ in self._bag.messages(self._topics, origin))
        return self._message_count

    def wait_for_subscribers(self, timeout_s: float) -> bool:
        """
        Wait until every publisher has a matched subscription, at most ``timeout_s`` s.

        :return: whether all were matched in time.
        """
        deadline = time.monotonic() + timeout_s
        while self._node.context.ok():
            if all(p.get_subscription_count() for _, p in self._publishers.values()):
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(min(0.01, MAX_SLEEP_S))
        return False

    def play(self) -> PlayStats:
        """Publish the bag (repeatedly with ``loop``); return when done or shut down."""
        stats = PlayStats(per_topic={output: 0 for output, _ in self._publishers.values()})
        lateness_sum = 0.0
        origin = self._origin()
        if origin is None:
            return stats
        while self._node.context.ok():
            start = next_clock = None
            behind_said = self._on_behind is None
            for message in self._bag.messages(self._topics, origin):
                if start is None:  # the bag's time starts when its first message is at hand
                    start = next_clock = time.monotonic()
                due = start + (message.log_time_ns - origin) / 1e9 / self._rate
                next_clock = self._wait(due, start, origin, next_clock, stats)
                if next_clock is None:
                    return self._finish(stats, lateness_sum)
                output, publisher = self._publishers[message.topic]
                publisher.publish(message.data)
                lateness = time.monotonic() - due
                if lateness > BEHIND_S and not behind_said:
                    behind_said = True
                    self._on_behind(lateness, (message.log_time_ns - origin) / 1e9
                                    + self._start_offset_ns / 1e9)
                lateness_sum += lateness
                stats.max_lateness_s = max(stats.max_lateness_s, lateness)
                stats.published += 1
                stats.per_topic[output] += 1
                if self._on_published is not None:
                    self._on_published()
            stats.loops += 1
            if not self._loop:
                break
        return self._finish(stats, lateness_sum)

    def close(self, ack_timeout_s: float = 2.0) -> None:
        """
        Wait for reliable subscribers to acknowledge, then destroy the publishers.

        Wait up to ``ack_timeout_s`` for reliable subscribers to acknowledge what was published
        (unless the context is shut down), then destroy the publishers.
        """
        deadline = time.monotonic() + ack_timeout_s
        for _, publisher in self._publishers.values():
            remaining = max(0.0, deadline - time.monotonic())
            if self._node.context.ok():
                publisher.wait_for_all_acked(Duration(nanoseconds=int(remaining * 1e9)))
            self._node.destroy_publisher(publisher)
        self._publishers = {}
        if self._clock is not None:
            self._node.destroy_publisher(self._clock)
            self._clock = None

    def _origin(self) -> int | None:
        """Log time (ns) the play starts at: the first message's plus the offset; None: empty."""
        for message in self._bag.messages(self._topics):
            return message.log_time_ns + self._start_offset_ns
        return None

    def _wait(self, due: float, start: float, origin: int, next_clock: float,
              stats: PlayStats) -> float | None:
        """
        Sleep until ``due`` (monotonic s), publishing /clock ticks on the way.

        :return: the next /clock tick time, or None if the context was shut down.
        """
        while True:
            if not self._node.context.ok():
                return None
            now = time.monotonic()
            if self._clock is not None and now >= next_clock:
                self._publish_clock(origin + int((now - start) * self._rate * 1e9))
                stats.clock_ticks += 1
                next_clock += self._clock_period_s
                continue
            if now >= due:
                return next_clock
            wake = min(due, next_clock) if self._clock is not None else due
            if wake - now > SPIN_WAIT_S:
                time.sleep(min(wake - now - SPIN_WAIT_S, MAX_SLEEP_S))
            # else: spin on the clock; time.sleep would wake 50-100 us late or worse

    def _publish_clock(self, bag_time_ns: int) -> None:
        message = Clock()
        message.clock.sec, message.clock.nanosec = divmod(bag_time_ns, 1_000_000_000)
        self._clock.publish(message)

    @staticmethod
    def _finish(stats: PlayStats, lateness_sum: float) -> PlayStats:
        stats.mean_lateness_s = lateness_sum / stats.published if stats.published else 0.0
        return stats
