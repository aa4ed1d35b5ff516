"""Reading a recorded platoon run back from its bag: the pieces ``platoon replay`` and ``platoon
report`` share.

A bag from ``platoon run --record`` holds the resolved scenario (latched on /platoon/scenario), the
run's start time (/plant/start_time) and every per-period topic, each message stamped with the
sample time it belongs to (platoon_ros.nodes.interfaces). Every error is a :class:`CliError` that
names the bag and the topic or field, so the commands print one line and exit with status 2.
"""
import yaml

from platoon_ros.bag.decode import decode
from platoon_ros.bag.errors import BagError
from platoon_ros.bag.reader import BagReader
from platoon_ros.cli.common import CliError
from platoon_ros.core.scenario import scenario_from_dict
from platoon_ros.nodes import interfaces as ifc

#: diagnostic_msgs/DiagnosticStatus levels by value.
LEVELS = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}


def open_bag(path):
    """The bag at ``path`` (a rosbag2 directory or one .mcap file); truncated files are recovered
    (see ``BagReader.recoveries``)."""
    try:
        return BagReader(path)
    except BagError as exc:
        raise CliError(str(exc)) from None


def require_topics(bag, topics, purpose):
    """Raise a CliError naming each of ``topics`` that the bag has no message of.

    :param purpose: what they are needed for, e.g. ``'replaying vehicle 2'``.
    """
    missing = [t for t in topics if t not in bag.topics or bag.topics[t].message_count == 0]
    if missing:
        raise CliError(f'{bag.path}: no messages on {", ".join(missing)}; {purpose} needs '
                       f'{", ".join(topics)} (record the run with `platoon run --record`)')


def recorded_scenario(bag):
    """The scenario of the run: the last message on /platoon/scenario, validated.

    :raises CliError: if it is not a YAML mapping; ScenarioError (naming the field) if it does not
        fit the schema.
    """
    require_topics(bag, [ifc.SCENARIO], 'reading the scenario of the run')
    _, message = decoded(bag, [ifc.SCENARIO])[ifc.SCENARIO][-1]
    try:
        raw = yaml.safe_load(message.data)
    except yaml.YAMLError as exc:
        raise CliError(f'{bag.path}: {ifc.SCENARIO}: not a YAML document ({exc})') from None
    if not isinstance(raw, dict):
        raise CliError(f'{bag.path}: {ifc.SCENARIO}: expected a YAML mapping (a scenario), got '
                       f'{type(raw).__name__}')
    return scenario_from_dict(raw, source=f'{bag.path} {ifc.SCENARIO}')


def start_time_ns(bag):
    """t0 of the run (ROS time, ns), from /plant/start_time."""
    require_topics(bag, [ifc.START_TIME], 'finding the start of the run')
    _, message = decoded(bag, [ifc.START_TIME])[ifc.START_TIME][-1]
    return ifc.stamp_ns(message.clock)


def decoded(bag, topics):
    """Every message of ``topics`` in recorded order, decoded, in one pass over the bag:
    ``{topic: [(BagMessage, message), ...]}``, an empty list for a topic the bag does not have."""
    found = {topic: [] for topic in topics}
    for record in bag.messages(topics):
        found[record.topic].append((record, decode(record)))
    return found


def run_periods(bag, scenario):
    """How many control periods the recorded run had: ``periods`` of the plant's last status on
    /diagnostics (``platoon/plant``, which it publishes as it ends the run, also at a collision) if the
    bag holds it, else the scenario's duration in periods (a bag cut before the end)."""
    status = last_statuses(decoded(bag, [ifc.DIAGNOSTICS])[ifc.DIAGNOSTICS]).get('platoon/plant')
    periods = None if status is None else status['values'].get('periods')
    return periods if isinstance(periods, int) else int(round(scenario.duration_s / scenario.control_period_s))


def period_of(msg, t0_ns, period_ns):
    """Period index ``n = (stamp - t0) // period`` of a message with a ``header``."""
    return (ifc.stamp_ns(msg.header.stamp) - t0_ns) // period_ns


def last_statuses(messages):
    """The last status of each name in decoded /diagnostics ``messages``, as ``{name: {'stamp_s',
    'level', 'message', 'values'}}`` (values as numbers where they parse)."""
    statuses = {}
    for _, msg in messages:
        for status in msg.status:
            statuses[status.name] = {
                'stamp_s': ifc.stamp_ns(msg.header.stamp) * 1e-9,
                'level': LEVELS.get(ord(status.level), str(ord(status.level))),  # a ROS byte field
                'message': status.message,
                'values': {kv.key: _number(kv.value) for kv in status.values},
            }
    return statuses


def _number(text):
    """A diagnostic value as an int or a float when it is one, else the text."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text
