"""
Recorder node: writes the topics it discovers into a rosbag2-layout MCAP bag.

Every ``discovery_period_s`` it lists the graph's topics and subscribes, with serialized
(``raw``) callbacks, to each selected topic that has publishers (by default every topic of the
platoon graph, /clock and /diagnostics: :data:`platoon_ros.nodes.interfaces.RECORD_REGEX`),
with a QoS that connects to all of them (:func:`platoon_ros.bag.ros_qos.subscription_qos`); the
publishers' offered QoS go into the bag. Log time is the receive time on the node clock: the
system clock, or under ``use_sim_time`` (as rosbag2's ``--use-sim-time``) the time of the last
/clock message received, 0 before the first (``platoon run --record`` sets it in lockstep, so a
lockstep run's bag spans 0 to the run's duration). With ``pace`` R < 1 (a paced realtime run,
platoon_ros.core.pacing) log times are the run's simulated time, from the start on
/plant/start_time (wall time before it), so that ``platoon play --rate 1`` shows the run's own time
axis. The executor takes serialized messages without
their message info, so the publish time recorded is the log time. Discovery and flushing run on
the system clock whatever the node clock. After writing each /plant/ground_truth message it
publishes that message's stamp on /recorder/progress: how far it has recorded, which the lockstep
plant waits on (docs/architecture.md, "Recording"). SIGINT and SIGTERM close the bag (MCAP footer,
``metadata.yaml``); a SIGKILL loses at most the chunk not yet flushed (``chunk_interval_s``).
"""
from dataclasses import dataclass
import re
import sys
import time

from platoon_ros.bag import ros_qos
from platoon_ros.bag.decode import message_class
from platoon_ros.bag.errors import BagError
from platoon_ros.bag.writer import BagWriter, COMPRESSIONS
from platoon_ros.core.pacing import check_pace, PacedClock
from platoon_ros.nodes import _cdr
from platoon_ros.nodes import interfaces as ifc
from platoon_ros.nodes.spin import parse_node_args, run_nodes
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter

# Hidden topics (a name part starting with "_") are recorded only when named in ``topics``.
_HIDDEN_PART = re.compile(r'(^|/)_')


@dataclass(frozen=True)
class RecorderConfig:
    """The recorder's validated parameters (see :class:`Recorder` for their meaning)."""

    output_dir: str
    topics: tuple[str, ...]
    topic_regex: re.Pattern | None
    exclude_regex: re.Pattern | None
    compression: str
    split_size_bytes: int
    split_duration_s: float
    chunk_size_bytes: int
    chunk_interval_s: float
    discovery_period_s: float
    queue_depth: int
    pace: float

    def selects(self, topic: str) -> bool:
        """
        Whether ``topic`` is to be recorded.

        Named in ``topics``, or visible and fully matching ``topic_regex``; and not matching
        ``exclude_regex``.
        """
        if self.exclude_regex is not None and self.exclude_regex.fullmatch(topic):
            return False
        if topic in self.topics:
            return True
        return bool(self.topic_regex is not None and self.topic_regex.fullmatch(topic)
                    and _HIDDEN_PART.search(topic) is None)


class Recorder(Node):
    """
    Discovers topics and records them into one bag.

    Parameters (all read once, at start):
    ``output_dir`` (bag directory, created; default ``rosbag2_<local date-time>``),
    ``topics`` (names to record), ``topic_regex`` (full-match pattern of names to record;
    with ``topics`` empty too, :data:`~platoon_ros.nodes.interfaces.RECORD_REGEX`; ``.*`` for
    every visible topic), ``exclude_regex``,
    ``compression`` (none|zstd|lz4), ``split_size_bytes``, ``split_duration_s``,
    ``chunk_size_bytes``, ``chunk_interval_s``, ``discovery_period_s``, ``queue_depth``.

    :raises ValueError: naming the parameter whose value is invalid.
    """

    def __init__(self, **node_options) -> None:
        """
        Create the recorder.

        :param node_options: keyword arguments of ``rclpy.node.Node`` (``parameter_overrides``
            for ``platoon record``, which runs the recorder in its own process).
        """
        super().__init__('recorder', **node_options)
        self._stopped = False
        self.config = self._read_parameters()
        self._writer = BagWriter(
            self.config.output_dir, compression=self.config.compression,
            split_size_bytes=self.config.split_size_bytes,
            split_duration_s=self.config.split_duration_s,
            chunk_size_bytes=self.config.chunk_size_bytes,
            chunk_interval_s=self.config.chunk_interval_s)
        self._recorded: dict[str, object] = {}
        self._progress = self.create_publisher(ifc.MESSAGE_TYPES[ifc.RECORDER_PROGRESS],
                                               ifc.RECORDER_PROGRESS, ifc.LATCHED_QOS)
        self._progress_msg = ifc.MESSAGE_TYPES[ifc.RECORDER_PROGRESS](
            frame_id=self.get_fully_qualified_name())
        self._refused: set[str] = set()
        self._clock_ns = 0  # the newest /clock message recorded (ns)
        self._paced = PacedClock(self.config.pace)  # anchored when /plant/start_time is recorded
        self.get_logger().info(f'recording into {self._writer.path}')
        # On the system clock: under use_sim_time, /clock starts only once every topic is recorded.
        wall = rclpy.clock.Clock()
        self.create_timer(self.config.discovery_period_s, self.discover, clock=wall)
        self.create_timer(self.config.chunk_interval_s / 2, self._writer.flush_if_due, clock=wall)
        self.discover()

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._writer.message_count

    def _declare(self, name: str, default: object, description: str,
                 **descriptor: object) -> object:
        return self.declare_parameter(
            name, default, ParameterDescriptor(description=description, **descriptor)).value

    def _read_parameters(self) -> RecorderConfig:
        """Declare every parameter and validate them all here."""
        output_dir = self._declare(
            'output_dir', '', 'Bag directory to create; empty: rosbag2_<date-time> in the '
            'working directory.')
        # Declared by type: a [] default would be typed BYTE_ARRAY and refuse string lists.
        topics = self._declare(
            'topics', Parameter.Type.STRING_ARRAY, 'Topic names to record (fully qualified); '
            "unset or empty, with topic_regex empty too: the platoon graph's topics, /clock "
            'and /diagnostics.') or []
        topic_regex = self._declare(
            'topic_regex', '', 'Record visible topics whose full name matches this regex (.* '
            'for all); empty, with topics also empty: ' + ifc.RECORD_REGEX)
        exclude_regex = self._declare(
            'exclude_regex', '', 'Never record topics whose full name matches this regex.')
        compression = self._declare(
            'compression', 'zstd', 'MCAP chunk compression: none, zstd or lz4.')
        split_size = self._declare(
            'split_size_bytes', 0, 'Start a new .mcap file once one holds this many bytes; '
            '0: never.', integer_range=[IntegerRange(from_value=0, to_value=2**62, step=1)])
        split_duration = self._declare(
            'split_duration_s', 0.0, 'Start a new .mcap file once one spans this many seconds '
            'of log time (sim time under use_sim_time); 0: never.',
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1e9)])
        chunk_size = self._declare(
            'chunk_size_bytes', 1 << 20, 'Write a chunk to disk once it holds this many bytes.',
            integer_range=[IntegerRange(from_value=1, to_value=2**31, step=1)])
        chunk_interval = self._declare(
            'chunk_interval_s', 0.5, 'Write a chunk to disk at least this often, seconds: the '
            'most a SIGKILL can lose.',
            floating_point_range=[FloatingPointRange(from_value=0.001, to_value=3600.0)])
        discovery_period = self._declare(
            'discovery_period_s', 1.0, 'How often to look for new topics, seconds.',
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=3600.0)])
        queue_depth = self._declare(
            'queue_depth', 1000, 'Subscription queue depth (KEEP_LAST), messages.',
            integer_range=[IntegerRange(from_value=1, to_value=1_000_000, step=1)])
        pace = self._declare(
            'pace', 1.0, 'Pace of a paced realtime run (simulated s per wall s, 0 < pace <= 1): '
            'log times in its simulated time; 1: the system clock.')

        try:
            pace = check_pace(pace)
        except ValueError as exc:
            raise ValueError(f'parameter {exc}') from None
        if compression not in COMPRESSIONS:
            raise ValueError(f'parameter compression: {compression!r} is not one of '
                             f'{sorted(COMPRESSIONS)}')
        bad_topics = [t for t in topics if not t.startswith('/')]
        if bad_topics:
            raise ValueError(f'parameter topics: {bad_topics} are not fully qualified '
                             '(they must start with "/")')
        if not topics and not topic_regex:
            topic_regex = ifc.RECORD_REGEX
        patterns = {}
        for name, text in (('topic_regex', topic_regex), ('exclude_regex', exclude_regex)):
            try:
                patterns[name] = re.compile(text) if text else None
            except re.error as exc:
                raise ValueError(f'parameter {name}: {text!r} is not a regex ({exc})') from None
        return RecorderConfig(
            output_dir=output_dir or time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S'),
            topics=tuple(topics), topic_regex=patterns['topic_regex'],
            exclude_regex=patterns['exclude_regex'], compression=compression,
            split_size_bytes=split_size, split_duration_s=split_duration,
            chunk_size_bytes=chunk_size, chunk_interval_s=chunk_interval,
            discovery_period_s=discovery_period, queue_depth=queue_depth, pace=pace)

    def discover(self) -> None:
        """Subscribe to the selected topics that appeared since the last call."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded or topic in self._refused:
                continue
            if not self.config.selects(topic):
                continue
            if len(types) != 1:
                self._refuse(topic, f'it has several types {types}')
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            self._subscribe(topic, types[0], publishers)

    def _subscribe(self, topic: str, type_name: str, publishers: list) -> None:
        try:
            msg_type = message_class(type_name)
            self._writer.add_topic(topic, type_name,
                                   [ros_qos.to_bag_qos(p.qos_profile) for p in publishers])
        except BagError as exc:
            self._refuse(topic, str(exc))
            return
        qos = ros_qos.subscription_qos(publishers, self.config.queue_depth)
        write = self._writer.write
        if self.get_parameter('use_sim_time').value:
            sim_now_ns = self._sim_now_ns

            if topic == ifc.CLOCK:
                def record(data: bytes) -> None:
                    self._clock_ns = max(self._clock_ns, _cdr.stamp_ns(data))
                    write(topic, data, sim_now_ns())
            else:
                def record(data: bytes) -> None:
                    write(topic, data, sim_now_ns())
        elif self.config.pace != 1.0:
            paced = self._paced

            def record(data: bytes) -> None:
                if topic == ifc.START_TIME and paced.t0_ns is None:
                    paced.t0_ns = _cdr.stamp_ns(data)
                wall_ns = time.time_ns()
                write(topic, data, wall_ns if paced.t0_ns is None else paced.sim_ns(wall_ns))
        else:
            # Without sim time the node clock reads the system clock; time_ns() reads the same
            # value in 0.1 us instead of the 3.5 us of Clock.now(), per message.
            def record(data: bytes) -> None:
                write(topic, data, time.time_ns())

        if topic == ifc.GROUND_TRUTH:
            record = self._acknowledging(record)
        self._recorded[topic] = self.create_subscription(
            msg_type, topic, record, qos, raw=True)
        self.get_logger().info(
            f'recording {topic} [{type_name}] from {len(publishers)} publisher(s), '
            f'{qos.reliability.name.lower()}/{qos.durability.name.lower()}')

    def _sim_now_ns(self) -> int:
        """
        Return the sim time (ns) under use_sim_time.

        It is the node clock's (the last /clock message its time source received), or the last
        /clock message recorded if that is later: the recorded ticks are reliable, the time
        source's subscription is best effort and can miss one.
        """
        return max(self._clock_ns, self.get_clock().now().nanoseconds)

    def _acknowledging(self, record):
        """
        ``record`` followed by the acknowledgement of what is now written.

        The ground truth's stamp on RECORDER_PROGRESS (backpressure for the lockstep plant;
        docs/architecture.md).
        """
        progress, message = self._progress, self._progress_msg

        def record_and_acknowledge(data: bytes) -> None:
            record(data)
            stamp_ns = _cdr.stamp_ns(data)
            message.stamp.sec, message.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
            progress.publish(message)
        return record_and_acknowledge

    def _refuse(self, topic: str, reason: str) -> None:
        self._refused.add(topic)
        self.get_logger().error(f'not recording {topic}: {reason}')

    def close(self) -> None:
        """Finish the bag (idempotent); works after the context was shut down."""
        self._writer.close()

    def stop(self) -> None:
        """Finish the bag and say so on stdout, once (the ordered shutdown's first step)."""
        if self._stopped:
            return
        self._stopped = True
        self.close()
        # Printed, not logged: /rosout may be gone by now.
        print(f'recorder: closed {self.config.output_dir}: {self.message_count} messages',
              flush=True)

    def destroy_node(self) -> None:
        """Finish the bag (:meth:`stop`), then destroy the node."""
        self.stop()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """
    Run the recorder until SIGINT or SIGTERM, then finish the bag.

    Exit status 2 (one line on stderr) on a bad parameter.
    """
    parse_node_args(__doc__, args)
    rclpy.init(args=args)
    sys.exit(run_nodes(lambda nodes: nodes.append(Recorder()), bad_input=(ValueError, BagError)))


if __name__ == '__main__':
    main()
