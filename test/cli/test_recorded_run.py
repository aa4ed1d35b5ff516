"""
``platoon run --record`` over the real graph, and what reads its bag.

Independent readers, ``platoon report`` against ``platoon sim``, ``platoon replay`` of the real
vehicle node, and bags left by a Ctrl-C of the run and by a SIGKILL of the recorder.

Each run is short (2 s of sim time, 12 nodes plus the recorder, lockstep) and on its own ROS
domain.
"""
import json
import os
import re
import signal
import sys
from test.bag.children import recorded_so_far
from test.cli.summaries import differences
from test.core.scenarios import SCENARIO_DIR
from test.machine import scaled
from test.procs import ProcessGroup, wait_until

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from platoon_ros.bag.decode import decode
from platoon_ros.bag.reader import BagReader
from platoon_ros.bag.writer import BagWriter
from platoon_ros.core.metrics import summary
from platoon_ros.core.scenario import load_scenario
from platoon_ros.core.scene import BOX_M, STATE_COLOURS
from platoon_ros.core.simulator import simulate_sampled
from platoon_ros.graph.domains import allocate_domain_id
from platoon_ros.graph.exit_status import ExitStatus
from platoon_ros.graph.ros_env import ros_environment
from platoon_ros.nodes import interfaces as ifc
import pytest
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import get_typestore, Stores
import yaml

pytestmark = pytest.mark.slow

PLATOON = [sys.executable, '-m', 'platoon_ros.cli.main']
RUN_TIMEOUT_S = 240.0
DURATION_S = 2.0


@pytest.fixture(scope='module')
def group(tmp_path_factory):
    """
    Return a process group on a ROS domain of its own for the module's runs.

    Stopped at the end.
    """
    with allocate_domain_id() as lease:
        processes = ProcessGroup(ros_environment(lease.domain_id),
                                 tmp_path_factory.mktemp('procs'))
        try:
            yield processes
        finally:
            processes.stop_all()


def recorded_run(group, out, name, scenario):
    """
    ``platoon run SCENARIO --duration 2 --record out/bag`` to completion.

    Returns (bag, run summary).
    """
    bag = out / 'bag'
    child = group.start(
        name, PLATOON + [
            'run', scenario, '--duration',
            str(DURATION_S), '--run-dir',
            str(out / 'run'), '--json',
            str(out / 'summary.json'), '--record',
            str(bag)
        ])
    assert child.wait(RUN_TIMEOUT_S) == 0, child.output_tail(40)
    # 41: the topics of 6 vehicles, 5 relays, the plant (/plant/markers too) and platoon run
    assert re.search(rf'bag: {re.escape(str(bag))}: \d+ messages on 41 topics',
                     child.stdout()), child.stdout()
    return bag, json.loads((out / 'summary.json').read_text())


@pytest.fixture(scope='module')
def baseline(group, tmp_path_factory):
    return recorded_run(group, tmp_path_factory.mktemp('baseline'), 'run_baseline',
                        'paper_baseline')


@pytest.fixture(scope='module')
def delay(group, tmp_path_factory):
    return recorded_run(group, tmp_path_factory.mktemp('delay'), 'run_delay', 'paper_delay')


def metadata_counts(bag):
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == sum(t['message_count']
                                        for t in info['topics_with_message_count'])
    return {
        t['topic_metadata']['name']: t['message_count']
        for t in info['topics_with_message_count']
    }


def test_the_bag_holds_the_whole_run(baseline):
    bag, run_summary = baseline
    counts = metadata_counts(bag)
    periods = round(DURATION_S / 0.01)
    assert counts[ifc.GROUND_TRUTH] == counts[ifc.CLOCK] == periods + 1
    for k in range(6):
        assert counts[f'/vehicle_{k}/control'] == counts[f'/vehicle_{k}/speed'] == periods
        assert counts[f'/vehicle_{k}/model'] == 1
    assert counts[ifc.SCENARIO] == counts[ifc.START_TIME] == 1
    stamps = [decode(m).header.stamp for m in BagReader(bag).messages([ifc.GROUND_TRUTH])]
    assert [ifc.stamp_ns(s)
            for s in stamps] == [n * 10_000_000 for n in range(periods + 1)], 'period 0 to the end'


def test_a_lockstep_bag_has_sim_time_as_log_time(baseline):
    """
    Check that the recorder of a lockstep run logs each message at the sim time of the last /clock.

    The bag spans 0 to the run's duration (so ``platoon play --rate 1`` takes that long,
    test/bag/test_player.py), each per-period message within a second of its stamp.
    """
    bag, _ = baseline
    reader = BagReader(bag)
    times = [message.log_time_ns for message in reader.messages()]
    duration_ns = round(DURATION_S * 1e9)
    assert (times[0], times[-1]) == (0, duration_ns)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['starting_time']['nanoseconds_since_epoch'] == 0
    assert info['duration']['nanoseconds'] == duration_ns
    per_period = [ifc.GROUND_TRUTH, ifc.CLOCK, '/vehicle_5/gap', '/vehicle_5/control']
    for message in reader.messages(per_period):
        stamp_ns = ifc.stamp_ns(decode(message).clock if message.topic == ifc.CLOCK
                                else decode(message).header.stamp)
        assert abs(message.log_time_ns - stamp_ns) < 1_000_000_000, (message.topic, stamp_ns)


def test_the_bag_holds_the_scene_every_tenth_period_at_the_ground_truth(baseline):
    bag, _ = baseline
    reader = BagReader(bag)
    truth = {ifc.stamp_ns(msg.header.stamp): msg.position
             for msg in map(decode, reader.messages([ifc.GROUND_TRUTH]))}
    scenes = [decode(m) for m in reader.messages([ifc.MARKERS])]
    every = round(0.1 / 0.01)  # markers_period_s, the plant's default
    stamps = [ifc.stamp_ns(scene.markers[0].header.stamp) for scene in scenes]
    assert stamps == [n * 10_000_000 for n in range(0, round(DURATION_S / 0.01) + 1, every)]
    for stamp, scene in zip(stamps, scenes):
        cubes, labels = scene.markers[:6], scene.markers[6:]
        assert [m.pose.position.x for m in cubes] == [y - BOX_M[0] / 2 for y in truth[stamp]]
        assert all(m.header.frame_id == ifc.MARKER_FRAME for m in scene.markers)
        assert all(label.text.split(': ')[1] in STATE_COLOURS for label in labels), labels


def test_mcap_and_rosbags_decode_every_message(baseline):
    bag, _ = baseline
    expected = metadata_counts(bag)
    mcap_counts = dict.fromkeys(expected, 0)
    for path in sorted(bag.glob('*.mcap')):
        with open(path, 'rb') as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            for _, channel, _, decoded in reader.iter_decoded_messages():
                assert decoded is not None
                mcap_counts[channel.topic] += 1
    assert mcap_counts == expected
    typestore = get_typestore(Stores.ROS2_JAZZY)
    rosbags_counts = dict.fromkeys(expected, 0)
    with RosbagsReader(bag) as reader:
        for connection, _, raw in reader.messages():
            typestore.deserialize_cdr(raw, connection.msgtype)
            rosbags_counts[connection.topic] += 1
    assert rosbags_counts == expected
    assert {name: t.message_count for name, t in BagReader(bag).topics.items()} == expected


def test_report_gives_the_metrics_of_platoon_sim(baseline, group, tmp_path):
    bag, run_summary = baseline
    out = tmp_path / 'report'
    child = group.start(
        'report', PLATOON +
        ['report', str(bag), '--json',
         str(out / 'report.json'), '--plots',
         str(out)])
    assert child.wait(120) == 0, child.output_tail(40)
    report = json.loads((out / 'report.json').read_text())
    scenario = load_scenario(SCENARIO_DIR / 'paper_baseline.yaml').with_duration(DURATION_S)
    expected = summary(scenario, simulate_sampled(scenario))
    assert report['mode'] == 'graph-lockstep' and differences(expected, report) == []
    # From the bag alone the report finds what platoon run found from the plant's ground truth
    # file.
    run_only = ('wall_time_s', 'timing')
    assert {key: report[key] for key in run_summary if key not in run_only} == {
        key: value for key, value in run_summary.items() if key not in run_only}
    assert report['complete'] and report['warnings'] == []
    assert [link['controls_received'] for link in report['links']] == [200] * 5
    # the watermarks are no controls
    assert [link['controls_altered'] for link in report['links']] == [0] * 5
    assert all(link['dropped'] == 0 and link['delay_max_s'] == 0.0 for link in report['links'])
    page = (out / 'index.html').read_text()
    for image in re.findall(r'<img src="([^"]+)"', page):
        assert (out / image).is_file(), image
    assert 'paper_baseline_relative.png' in page and 'paper_baseline_absolute.png' in page
    for gap in report['final_gaps_m'] + [report['min_gap_m'], report['max_abs_rel_speed_mps']]:
        assert f'{gap:.6g}' in page


@pytest.mark.flaky(reruns=2)  # OPEN: once in three full-suite runs the replayed vehicle published
# nothing for period 0 within 15 s; it passed alone 9 of 9 times, also under load. Suspects: Fast
# DDS shared-memory ports left by processes SIGKILLed earlier in the suite on the same (reused)
# domain id.
def test_replay_reproduces_the_recorded_controls_and_catches_a_changed_gain(delay, group):
    bag, _ = delay
    same = group.start('replay_same', PLATOON + ['replay', str(bag), '--vehicle', '5'])
    assert same.wait(120) == 0, same.output_tail(20)
    assert '200 controls compared: largest |replayed - recorded| = 0 m/s^2' in same.stdout(
    ), same.stdout()
    changed = group.start('replay_beta', PLATOON +
                          ['replay', str(bag), '--vehicle', '5', '--param', 'beta=120'])
    assert changed.wait(120) == 1, changed.output_tail(20)
    largest = float(
        re.search(r'largest \|replayed - recorded\| = (\S+) m/s\^2', changed.stdout()).group(1))
    assert largest > 1.0 and 'FAIL: tolerance 1e-09 m/s^2' in changed.stdout()


def test_replay_does_not_depend_on_the_order_across_topics(delay, group, tmp_path):
    """
    Check that a recorder that falls behind takes each topic's backlog in turn.

    Here vehicle 5's gaps are logged 40 periods late, past the replay's flow-control window.
    """
    bag, _ = delay
    reader = BagReader(bag)

    def period(message):
        return ifc.stamp_ns(decode(message).header.stamp) // 10_000_000
    speed_logged = {period(m): m.log_time_ns for m in reader.messages(['/vehicle_5/speed'])}
    reordered = []
    for message in reader.messages():
        log_ns = message.log_time_ns
        if message.topic == '/vehicle_5/gap':
            log_ns = speed_logged[min(period(message) + 40, max(speed_logged))] + 1
        reordered.append((log_ns, message))
    shifted = tmp_path / 'shifted'
    with BagWriter(shifted) as writer:
        for topic in reader.topics.values():
            writer.add_topic(topic.name, topic.type, topic.offered_qos_profiles)
        for log_ns, message in sorted(reordered, key=lambda entry: entry[0]):
            writer.write(message.topic, message.data, log_ns)
    child = group.start('replay_shifted', PLATOON + ['replay', str(shifted), '--vehicle', '5'])
    assert child.wait(120) == 0, child.output_tail(20)
    assert '200 controls compared: largest |replayed - recorded| = 0 m/s^2' in child.stdout()


def test_replay_of_a_truncated_bag_fails_naming_the_missing_periods(delay, group, tmp_path):
    """
    Check that the replay of a truncated bag compares what it holds and exits 1.

    A bag cut in the middle (a recorder killed mid-run) holds only some of the run's periods: the
    replay compares those and exits 1, since the run had more.
    """
    bag, _ = delay
    (mcap,) = bag.glob('*.mcap')
    cut = tmp_path / 'cut'
    cut.mkdir()
    data = mcap.read_bytes()
    (cut / mcap.name).write_bytes(data[:len(data) // 2])
    child = group.start('replay_cut', PLATOON + ['replay', str(cut), '--vehicle', '5'])
    assert child.wait(120) == 1, child.output_tail(20)
    compared = int(
        re.search(r'(\d+) controls compared: largest \|replayed - recorded\| = 0 m/s\^2',
                  child.stdout()).group(1))
    assert 0 < compared < 200, child.stdout()
    assert (
        f'the bag is incomplete: {compared} of the 200 controls vehicle 5 computed in the run '
        '(200 periods)'
        in child.stdout()), child.stdout()
    assert 'FAIL: tolerance 1e-09 m/s^2' in child.stdout() and 'truncated' in child.stderr()


def start_long_run(group, tmp_path, name):
    """
    ``platoon run paper_delay --record`` (100 s of sim time), once it records.

    Returns (child, bag, run dir).
    """
    bag, run_dir = tmp_path / 'bag', tmp_path / 'run'
    child = group.start(
        name, PLATOON + ['run', 'paper_delay', '--run-dir',
                         str(run_dir), '--record',
                         str(bag)])
    wait_until(lambda: recorded_so_far(bag) > 2000 or not child.running(), 120,
               f'2000 messages recorded in {bag}\n{child.output_tail()}')
    assert child.running(), child.output_tail(40)
    return child, bag, run_dir


def gapless_ground_truth(reader):
    """Periods of the recorded ground truth; asserts they are 0, 1, 2, ... with nothing missing."""
    periods = [
        ifc.stamp_ns(decode(m).header.stamp) // 10_000_000
        for m in reader.messages([ifc.GROUND_TRUTH])
    ]
    assert periods == list(range(len(periods))) and periods
    return periods


def test_ctrl_c_of_the_run_leaves_a_complete_bag(group, tmp_path):
    child, bag, _ = start_long_run(group, tmp_path, 'interrupted')
    child.send_signal(signal.SIGINT)
    assert child.wait(60) == 130, child.output_tail(40)
    reader = BagReader(bag)
    assert not reader.truncated and reader.metadata is not None
    counts = metadata_counts(bag)
    decoded = dict.fromkeys(counts, 0)
    for message in reader.messages():
        decode(message)
        decoded[message.topic] += 1
    assert decoded == counts
    assert len(gapless_ground_truth(reader)) > 50


def test_sigkill_of_the_recorder_leaves_a_bag_readable_to_its_last_chunk(group, tmp_path):
    child, bag, run_dir = start_long_run(group, tmp_path, 'recorder_killed')
    (recorder,) = _pids(f'{run_dir}/params/recorder.yaml')
    flushed = recorded_so_far(bag)
    os.kill(recorder, signal.SIGKILL)
    assert child.wait(scaled(60.0)) == ExitStatus.RUN_FAILED, child.output_tail(40)
    assert 'node recorder exited early with status -9' in child.stderr()
    reader = BagReader(bag)
    assert reader.metadata is None and reader.truncated
    assert reader.message_count >= flushed
    for message in reader.messages():
        decode(message)
    periods = gapless_ground_truth(reader)
    report = group.start('report_killed', PLATOON + ['report', str(bag)])
    assert report.wait(120) == 0, report.output_tail(20)
    assert 'truncated, recovered' in report.stderr()
    assert f'{periods[-1] / 100:g} s' in report.stdout().splitlines()[0]


def _pids(argument):
    """Return the PIDs of the processes with ``argument`` on their command line (from /proc)."""
    pids = []
    for entry in os.listdir('/proc'):
        try:
            with open(f'/proc/{entry}/cmdline', 'rb') as f:
                args = f.read().decode(errors='replace').split('\0')
        except OSError:
            continue
        if entry.isdigit() and argument in args:
            pids.append(int(entry))
    return pids
