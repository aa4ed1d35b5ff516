"""Whether a recorded bag is whole (platoon_ros.graph.completeness)."""
from test.cli.platoon_bags import write_simulated_bag
from test.core.scenarios import SCENARIO_DIR

from platoon_ros.bag.decode import decode
from platoon_ros.bag.reader import BagReader
from platoon_ros.bag.writer import BagWriter
from platoon_ros.graph.completeness import missing_messages, relay_lag_periods
from platoon_ros.graph.recorded import recorded_scenario
from platoon_ros.nodes import interfaces as ifc


def test_missing_messages_names_each_incomplete_topic(tmp_path):
    bag = tmp_path / 'bag'
    result = write_simulated_bag(bag, SCENARIO_DIR / 'paper_baseline.yaml', 0.5)
    reader = BagReader(bag)
    periods = len(result.t) - 1
    assert missing_messages(reader, 6, periods, lockstep=True) == []
    assert missing_messages(reader, 6, periods + 1, lockstep=False)[0] == (
        '/plant/ground_truth: 51 messages recorded, the run published 52; periods in the bag: 0-50'
    )
    assert missing_messages(reader, 7, periods, lockstep=True)[-1] == (
        '/vehicle_6/control: 0 messages recorded, the run published 50')


def test_missing_messages_says_which_periods_the_bag_holds(tmp_path):
    source, holed = tmp_path / 'bag', tmp_path / 'holed'
    write_simulated_bag(source, SCENARIO_DIR / 'paper_baseline.yaml', 0.5)
    reader = BagReader(source)
    with BagWriter(holed) as writer:
        for topic in reader.topics.values():
            writer.add_topic(topic.name, topic.type, topic.offered_qos_profiles)
        for message in reader.messages():
            period = ifc.stamp_ns(decode(message).header.stamp) // 10_000_000 \
                if message.topic == '/vehicle_2/gap' else None
            if period not in (7, 8, 30):
                writer.write(message.topic, message.data, message.log_time_ns)
    assert missing_messages(BagReader(holed), 6, 50, lockstep=True) == [
        '/vehicle_2/gap: 47 messages recorded, the run published 50; periods in the bag: 0-6, '
        '9-29, 31-49'
    ]


def test_missing_messages_checks_the_relayed_controls_when_every_link_delivers_each_once(tmp_path):
    source, holed = tmp_path / 'bag', tmp_path / 'holed'
    write_simulated_bag(source, SCENARIO_DIR / 'paper_delay.yaml', 0.5)
    reader = BagReader(source)
    scenario = recorded_scenario(reader)
    lag = relay_lag_periods(scenario, lockstep=True)
    assert lag == 20 and relay_lag_periods(scenario, lockstep=False) is None
    assert missing_messages(reader, 6, 50, lockstep=True, relay_lag_periods=lag) == []
    with BagWriter(holed) as writer:
        for topic in reader.topics.values():
            writer.add_topic(topic.name, topic.type, topic.offered_qos_profiles)
        dropped = 0
        for message in reader.messages():
            if message.topic == '/vehicle_3/predecessor_control' and dropped < 5:
                dropped += 1
                continue
            writer.write(message.topic, message.data, message.log_time_ns)
    problems = missing_messages(BagReader(holed), 6, 50, lockstep=True, relay_lag_periods=lag)
    assert len(problems) == 1 and problems[0].startswith('/vehicle_3/predecessor_control: ')
