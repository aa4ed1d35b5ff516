"""
Bad input to ``platoon report``, ``replay`` and ``play``.

Exit status 2 and one line on stderr that names the bag and what is wrong, never a traceback.
"""
from test.bag.samples import write_sample_bag
from test.cli.platoon_bags import write_simulated_bag
from test.core.scenarios import SCENARIO_DIR

from mcap.reader import make_reader
from platoon_ros.bag.reader import BagReader
from platoon_ros.bag.writer import BagWriter
from platoon_ros.cli.main import main
import pytest

BASELINE = SCENARIO_DIR / 'paper_baseline.yaml'


def fails(capsys, *argv):
    """
    Run ``platoon *argv`` in this process.

    Assert exit status 2 and return its one-line error.
    """
    assert main(list(argv)) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if not line.startswith('platoon play: warning')]
    assert len(lines) == 1 and lines[0].startswith('platoon: error: '), err
    assert 'Traceback' not in err
    return lines[0]


@pytest.fixture(scope='module')
def platoon_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('bags') / 'baseline'
    write_simulated_bag(path, BASELINE, 1.0, chunk_size_bytes=8_192)
    return path


@pytest.fixture
def corrupt_bag(platoon_bag, tmp_path):
    """
    Return a copy of ``platoon_bag`` with a byte flipped in its largest chunk.

    A copy of ``platoon_bag`` with a byte flipped in its largest chunk (complete file, CRC wrong),
    one that holds messages of every topic (the first chunks hold each topic's first message only).
    """
    path = tmp_path / 'corrupt'
    path.mkdir()
    for source in platoon_bag.iterdir():
        (path / source.name).write_bytes(source.read_bytes())
    (mcap,) = path.glob('*.mcap')
    with open(mcap, 'rb') as stream:
        chunk = max(make_reader(stream).get_summary().chunk_indexes, key=lambda c: c.chunk_length)
    data = bytearray(mcap.read_bytes())
    data[chunk.chunk_start_offset + chunk.chunk_length - 10] ^= 0xFF
    mcap.write_bytes(bytes(data))
    return path


@pytest.mark.parametrize('command', [['report'], ['replay', '--vehicle', '1'], ['play']])
def test_not_a_bag(capsys, tmp_path, command):
    assert 'no such bag directory' in fails(capsys, command[0], str(tmp_path / 'missing'),
                                            *command[1:])
    assert 'not a bag (no metadata.yaml and no .mcap file)' in fails(capsys, command[0],
                                                                     str(tmp_path), *command[1:])
    garbage = tmp_path / 'garbage.mcap'
    garbage.write_bytes(b'not an mcap file at all')
    assert 'garbage.mcap: not an MCAP file' in fails(capsys, command[0], str(garbage),
                                                     *command[1:])


@pytest.mark.parametrize('command', [['report'], ['replay', '--vehicle', '1']])
def test_corrupt_chunk(capsys, corrupt_bag, command):
    assert 'corrupt chunk' in fails(capsys, command[0], str(corrupt_bag), *command[1:])


def test_play_of_a_corrupt_chunk(process_group, corrupt_bag):
    child = process_group.start_python('play', '-m', 'platoon_ros.cli.main', 'play',
                                       str(corrupt_bag))
    assert child.wait(60) == 2, child.output_tail()
    errors = [line for line in child.stderr().splitlines() if line.startswith('platoon: error: ')]
    assert len(errors) == 1 and 'corrupt chunk' in errors[0], child.stderr()
    assert 'Traceback' not in child.stderr()


def test_bag_without_ground_truth_or_scenario(capsys, tmp_path):
    no_truth = tmp_path / 'no_truth'
    write_simulated_bag(no_truth, BASELINE, 0.1, ground_truth=False)
    assert 'no messages on /plant/ground_truth; a report needs' in fails(
        capsys, 'report', str(no_truth))
    no_scenario = tmp_path / 'no_scenario'
    write_simulated_bag(no_scenario, BASELINE, 0.1, scenario=False)
    for command in (['report'], ['replay', '--vehicle', '2']):
        assert 'no messages on /platoon/scenario' in fails(capsys, command[0], str(no_scenario),
                                                           *command[1:])
    samples = tmp_path / 'samples'
    write_sample_bag(samples, 10)
    assert 'samples: no messages on /platoon/scenario' in fails(capsys, 'report', str(samples))


def test_replay_needs_a_vehicle_of_the_run_and_its_inputs(capsys, platoon_bag, tmp_path):
    for k in ('6', '-1'):
        assert f'--vehicle {k}: the recorded run paper_baseline has vehicles 0..5' in fails(
            capsys, 'replay', str(platoon_bag), '--vehicle', k)
    assert "--param 'beta': expected NAME=VALUE" in fails(
        capsys, 'replay', str(platoon_bag), '--vehicle', '2', '--param', 'beta')
    assert "--param 'betta=120': the vehicle has no parameter 'betta'; expected one of " in fails(
        capsys, 'replay', str(platoon_bag), '--vehicle', '2', '--param', 'betta=120')
    samples = tmp_path / 'samples'
    write_sample_bag(samples, 10)
    assert 'no messages on /platoon/scenario' in fails(capsys, 'replay', str(samples), '--vehicle',
                                                       '1')


def test_replay_of_a_bag_without_predecessor_controls(capsys, tmp_path):
    """
    Check the replay of a bag recorded without the relays' output.

    A bag recorded without the relays' output (say --exclude '.*predecessor_control').
    """
    full = tmp_path / 'full'
    write_simulated_bag(full, BASELINE, 0.1)
    reader = BagReader(full)
    partial = tmp_path / 'partial'
    with BagWriter(partial) as writer:
        kept = [t for t in reader.topics.values() if not t.name.endswith('predecessor_control')]
        for topic in kept:
            writer.add_topic(topic.name, topic.type, topic.offered_qos_profiles)
        for message in reader.messages([t.name for t in kept]):
            writer.write(message.topic, message.data, message.log_time_ns)
    line = fails(capsys, 'replay', str(partial), '--vehicle', '3')
    assert 'no messages on /vehicle_3/predecessor_control; replaying vehicle 3 needs' in line
