"""
Recorder throughput: topics from publisher processes into the recorder node.

Recorder throughput: N topics at R Hz from publisher processes over loopback DDS into the recorder
node (a process), against the raw ``mcap`` writer and BagWriter on the same messages.

    python bench/bench_bag.py [--topics 50] [--rate 1000] [--duration 10] [--publishers 2]

Each publisher process waits until the recorder subscribes to all its topics, publishes
``std_msgs/String`` messages (``--payload`` bytes of text carrying the topic and a sequence
number) on its share of the topics at the given rate for the given time, waits until the
recorder acknowledged them (reliable QoS) and reports what it published. The recorder is then
stopped with SIGINT and its bag read back: drops are published minus recorded messages, rates
are taken over the recorded log-time span. This runs twice: with the project's Fast DDS
profile and with larger shared-memory queues. A third run replaces the recorder by a process
whose raw subscriptions only count (the rclpy floor). The messages are then written, in the
same process as this script, with ``mcap.writer.Writer`` (zstd, 1 MiB chunks) and with
:class:`platoon_ros.bag.writer.BagWriter`, for the writers' own speed. "per CPU-second" rows
divide the messages taken by the CPU time (user + system) of that process's whole life.
"""
import argparse
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from platoon_ros.graph.domains import allocate_domain_id  # noqa: E402
from platoon_ros.graph.ros_env import config_path, FASTDDS_PROFILE, ros_environment  # noqa: E402

STRING_TYPE = 'std_msgs/msg/String'


def cdr_string(text: str) -> bytes:
    """Return the CDR (little endian) serialization of ``std_msgs/String(data=text)``."""
    data = text.encode() + b'\0'
    return b'\x00\x01\x00\x00' + len(data).to_bytes(4, 'little') + data


def publish(topics: list[str], rate_hz: float, duration_s: float, payload: int) -> int:
    """
    Run a publisher process: see the module docstring.

    Prints ``published N``.
    """
    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile
    from std_msgs.msg import String

    rclpy.init()
    node = rclpy.create_node(f'bench_publisher_{os.getpid()}')
    publishers = [node.create_publisher(String, t, QoSProfile(depth=1000)) for t in topics]
    deadline = time.monotonic() + 30
    while not all(p.get_subscription_count() for p in publishers):
        if time.monotonic() > deadline:
            print('no recorder subscription after 30 s', flush=True)
            return 3
        time.sleep(0.01)
    print('matched', flush=True)
    rounds = int(rate_hz * duration_s)
    padding = 'x' * payload
    start = time.monotonic()
    for i in range(rounds):
        delay = start + i / rate_hz - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        for topic, publisher in zip(topics, publishers):
            publisher.publish(cdr_string(f'{topic} {i:09d} {padding}'))
    late_s = time.monotonic() - start - duration_s
    for publisher in publishers:
        publisher.wait_for_all_acked(Duration(seconds=30))
    print(f'published {rounds * len(topics)} late {late_s:.3f}', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def count_only(topics: list[str]) -> int:
    """
    Floor process body: raw subscriptions like the recorder's that only count.

    Prints ``received N`` every 0.5 s and at exit. Measures what rclpy alone costs per message.
    """
    from platoon_ros.nodes.spin import spin
    import rclpy
    from rclpy.qos import QoSProfile
    from std_msgs.msg import String

    rclpy.init()
    node = rclpy.create_node('bench_counter')
    received = [0]

    def count(data: bytes) -> None:
        received[0] += 1

    for topic in topics:
        node.create_subscription(String, topic, count, QoSProfile(depth=1000), raw=True)
    node.create_timer(0.5, lambda: print(f'received {received[0]}', flush=True))
    try:
        spin(node)
    finally:
        print(f'received {received[0]}', flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def start(argv: list[str], env: dict[str, str], log: Path) -> subprocess.Popen:
    """
    Return a child in its own session (so that its whole group can be signalled).

    Output to log.
    """
    with open(log, 'wb') as out:
        return subprocess.Popen(argv, env=env, stdout=out, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True)


def stop(process: subprocess.Popen, timeout_s: float = 15.0) -> None:
    """SIGINT the child's group, then SIGKILL it if still running after ``timeout_s``."""
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGINT)
        try:
            process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(5)


def reap_cpu_seconds(process: subprocess.Popen, timeout_s: float) -> float:
    """Wait for a signalled child to exit; return the CPU time (user + system, s) it used."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        pid, status, usage = os.wait4(process.pid, os.WNOHANG)
        if pid:
            process.returncode = os.waitstatus_to_exitcode(status)
            return usage.ru_utime + usage.ru_stime
        time.sleep(0.05)
    raise RuntimeError(f'child {process.pid} still running {timeout_s} s after SIGINT')


def wait_for(predicate, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise RuntimeError(f'timed out after {timeout_s} s waiting for {what}')
        time.sleep(0.05)


def on_disk(bag: Path) -> int:
    """Messages of the bag being recorded that are already readable."""
    from platoon_ros.bag.errors import BagError
    from platoon_ros.bag.reader import BagReader
    try:
        return BagReader(bag).message_count
    except BagError:
        return 0


def large_shm_profile(out: Path) -> Path:
    """
    Write the project's Fast DDS profile with larger shared-memory queues.

    The project's Fast DDS profile with larger shared-memory queues (8 MiB segment, 8192 port queue
    entries instead of 512 KiB and 512), written to ``out``.
    """
    text = config_path(FASTDDS_PROFILE).read_text()
    shm = '<type>SHM</type>'
    if shm not in text:
        raise RuntimeError(f'{config_path(FASTDDS_PROFILE)}: no SHM transport to enlarge')
    out.write_text(text.replace(shm, shm + '<segment_size>8388608</segment_size>'
                                '<port_queue_capacity>8192</port_queue_capacity>', 1))
    return out


def record_run(args, work: Path, profile: Path | None, counter: bool = False) -> dict:
    """
    Run the publishers and recorder processes; return published/recorded counts and messages.

    :param profile: Fast DDS profile file for every process; None keeps the project's.
    :param counter: run the counting subscriber of :func:`count_only` instead of the recorder
        (no bag, no messages returned).
    """
    from platoon_ros.bag.reader import BagReader

    topics = [f'/bench/topic_{i:02d}' for i in range(args.topics)]
    shares = [topics[i::args.publishers] for i in range(args.publishers)]
    work.mkdir()
    bag = work / 'bag'
    with allocate_domain_id() as lease:
        env = ros_environment(lease.domain_id)
        env['ROS_LOG_DIR'] = str(work / 'ros_log')
        if profile is not None:
            env['FASTDDS_DEFAULT_PROFILES_FILE'] = env['FASTRTPS_DEFAULT_PROFILES_FILE'] = (
                str(profile))
        children = []
        try:
            if counter:
                recorder = start([sys.executable, __file__, '--count-only', *topics], env,
                                 work / 'recorder.log')
            else:
                recorder = start(
                    [sys.executable, '-m', 'platoon_ros.nodes.recorder', '--ros-args',
                     '-p', f'output_dir:={bag}', '-p', 'topic_regex:=/bench/.*',
                     '-p', f'compression:={args.compression}',
                     '-p', 'discovery_period_s:=0.2'], env, work / 'recorder.log')

            def taken() -> int:
                if not counter:
                    return on_disk(bag)
                words = (work / 'recorder.log').read_text().split()
                return int(words[-1]) if words else 0

            children.append(recorder)
            logs = []
            for k, share in enumerate(shares):
                logs.append(work / f'publisher_{k}.log')
                children.append(start(
                    [sys.executable, __file__, '--publish', *share, '--rate', str(args.rate),
                     '--duration', str(args.duration), '--payload', str(args.payload)],
                    env, logs[-1]))
            publishers = children[1:]
            wait_for(lambda: all(p.poll() is not None for p in publishers),
                     args.duration + 120, 'the publishers to finish')
            published, late_s = 0, 0.0
            for log in logs:
                words = log.read_text().split()
                if 'published' not in words:
                    raise RuntimeError(f'{log}: publisher failed:\n{log.read_text()}')
                published += int(words[words.index('published') + 1])
                late_s = max(late_s, float(words[words.index('late') + 1]))
            # The publishers were acknowledged; give the recorder until its flushed count stops
            # growing (chunks are flushed every 0.5 s) to take the last ones from its queues.
            last = -1
            while taken() != last and taken() < published:
                last = taken()
                time.sleep(1.5)
            os.killpg(recorder.pid, signal.SIGINT)
            recorder_cpu_s = reap_cpu_seconds(recorder, 30.0)
            if recorder.returncode != 0:
                raise RuntimeError(f'recorder exit {recorder.returncode}: '
                                   f'{(work / "recorder.log").read_text()[-2000:]}')
        finally:
            for child in children:
                stop(child)
    if counter:
        return {'published': published, 'late_s': late_s, 'recorder_cpu_s': recorder_cpu_s,
                'recorded': taken()}
    reader = BagReader(bag)
    messages = list(reader.messages())
    span_s = (messages[-1].log_time_ns - messages[0].log_time_ns) / 1e9 if messages else 0.0
    return {'published': published, 'late_s': late_s, 'recorder_cpu_s': recorder_cpu_s,
            'recorded': len(messages), 'span_s': span_s,
            'bytes': sum(len(m.data) for m in messages), 'messages': messages}


def drops_by_position(messages, topics: int, rounds: int) -> dict[str, int]:
    """
    Missing sequence numbers per topic.

    Counted before the first received one of the topic ('start'), after its last ('end') or between
    ('middle').
    """
    seen: dict[str, list[int]] = {}
    for message in messages:
        topic, seq = message.data[8:].split(b' ', 2)[:2]
        seen.setdefault(topic, []).append(int(seq))
    position = {'start': rounds * (topics - len(seen)), 'middle': 0, 'end': 0}
    for seqs in seen.values():
        position['start'] += min(seqs)
        position['end'] += rounds - 1 - max(seqs)
        position['middle'] += max(seqs) - min(seqs) + 1 - len(set(seqs))
    return position


def raw_mcap_rate(messages, path: Path) -> float:
    """Seconds for ``mcap.writer.Writer`` (zstd, 1 MiB chunks) to write the messages."""
    from mcap.writer import CompressionType, Writer

    started = time.perf_counter()
    with open(path, 'wb') as stream:
        writer = Writer(stream, chunk_size=1 << 20, compression=CompressionType.ZSTD)
        writer.start(profile='ros2', library='bench')
        schema = writer.register_schema(STRING_TYPE, 'ros2msg', b'string data\n')
        channels = {}
        for message in messages:
            channel = channels.get(message.topic)
            if channel is None:
                channel = channels[message.topic] = writer.register_channel(
                    message.topic, 'cdr', schema)
            writer.add_message(channel, message.log_time_ns, message.data,
                               message.publish_time_ns)
        writer.finish()
    return time.perf_counter() - started


def bag_writer_rate(messages, path: Path, compression: str) -> float:
    """Seconds for BagWriter to write the messages (topics declared first, not timed)."""
    from platoon_ros.bag.writer import BagWriter

    with BagWriter(path, compression=compression) as writer:
        for topic in sorted({m.topic for m in messages}):
            writer.add_topic(topic, STRING_TYPE)
        started = time.perf_counter()
        for message in messages:
            writer.write(message.topic, message.data, message.log_time_ns,
                         message.publish_time_ns)
        writer.flush()
        return time.perf_counter() - started


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--topics', type=int, default=50, help='number of topics (default 50)')
    parser.add_argument('--rate', type=float, default=1000.0, help='Hz per topic (default 1000)')
    parser.add_argument('--duration', type=float, default=10.0, help='seconds (default 10)')
    parser.add_argument('--publishers', type=int, default=2, help='publisher processes')
    parser.add_argument('--payload', type=int, default=64, help='padding bytes per message')
    parser.add_argument('--compression', default='zstd', choices=('none', 'zstd', 'lz4'))
    parser.add_argument('--publish', nargs='+', metavar='TOPIC', help=argparse.SUPPRESS)
    parser.add_argument('--count-only', nargs='+', metavar='TOPIC', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.publish:
        return publish(args.publish, args.rate, args.duration, args.payload)
    if args.count_only:
        return count_only(args.count_only)

    offered = args.topics * args.rate
    rounds = int(args.rate * args.duration)
    rows = []
    notes = []
    with tempfile.TemporaryDirectory(prefix='bench_bag_') as tmp:
        work = Path(tmp)
        profiles = [('project DDS profile', None),
                    ('large SHM queues', large_shm_profile(work / 'large_shm.xml'))]
        for label, profile in profiles:
            run = record_run(args, work / label.replace(' ', '_'), profile)
            count, megabytes, span = run['recorded'], run['bytes'] / 1e6, run['span_s']
            drops = run['published'] - count
            rows.append((f'recorder, {label}', count / span, megabytes / span,
                         f'{drops} of {run["published"]}'))
            rows.append(('  same, per recorder CPU-second', count / run['recorder_cpu_s'],
                         megabytes / run['recorder_cpu_s'], '-'))
            where = drops_by_position(run['messages'], args.topics, rounds)
            notes.append(f'{label}: recorder CPU {run["recorder_cpu_s"]:.1f} s over '
                         f'{span:.1f} s recorded, publishers ended {run["late_s"]:.2f} s late, '
                         f'drops at start/middle/end of the streams {where["start"]}/'
                         f'{where["middle"]}/{where["end"]}')
            results = (count / span, drops)
            messages = run['messages']
        floor = record_run(args, work / 'counter', profiles[1][1], counter=True)
        rows.append(('rclpy counting only, large SHM', None, None,
                     f'{floor["published"] - floor["recorded"]} of {floor["published"]}'))
        rows.append(('  same, per subscriber CPU-second',
                     floor['recorded'] / floor['recorder_cpu_s'], None, '-'))
        raw_s = raw_mcap_rate(messages, work / 'raw.mcap')
        ours_s = bag_writer_rate(messages, work / 'ours', args.compression)
    megabytes = sum(len(m.data) for m in messages) / 1e6
    rows.append(('mcap.writer.Writer, in-process', len(messages) / raw_s, megabytes / raw_s, '-'))
    rows.append(('BagWriter, in-process', len(messages) / ours_s, megabytes / ours_s, '-'))
    print(f'\n{args.topics} topics x {args.rate:g} Hz = {offered:,.0f} msg/s offered for '
          f'{args.duration:g} s by {args.publishers} publisher process(es), '
          f'{megabytes * 1e6 / len(messages):.0f} B/msg, compression {args.compression}, '
          f'{os.cpu_count()} cores')
    print(f'{"":38} {"messages/s":>12} {"MB/s":>8} {"drops":>18}')
    for name, rate, mb_rate, drop in rows:
        rate_text = '-' if rate is None else f'{rate:,.0f}'
        mb_text = '-' if mb_rate is None else f'{mb_rate:.2f}'
        print(f'{name:38} {rate_text:>12} {mb_text:>8} {drop:>18}')
    for note in notes:
        print(note)
    rate, drops = results
    ratio = rate / (len(messages) / raw_s)
    met = drops == 0 and rate >= 20_000 and ratio >= 0.5
    print(f'recorder (large SHM queues) / raw mcap writer: {ratio:.2f}; goal (>= 20,000 msg/s, '
          f'no drop, >= 0.5 of the raw writer): {"met" if met else "NOT met"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
