"""
Reading a recorded platoon run back from its bag.

The pieces ``platoon replay`` and ``platoon report`` share.

A bag from ``platoon run --record`` holds the resolved scenario (latched on /platoon/scenario), the
run's start time (/plant/start_time) and every per-period topic, each message stamped with the
sample time it belongs to (platoon_ros.nodes.interfaces). The plant's own record of a run (its
``output_path``, which ``platoon run`` reads) is a bag of the same messages on /plant/start_time,
/plant/ground_truth and /diagnostics: :func:`ground_truth` turns them into the run's ground truth
for both (docs/architecture.md, "Results"). Every error is a :class:`GraphError` that names the bag
and the topic or field, so the commands print one line and exit with status 2.
"""
import math
from typing import NamedTuple

import numpy as np
from platoon_ros.bag.decode import decode
from platoon_ros.bag.errors import BagError
from platoon_ros.bag.reader import BagReader
from platoon_ros.core.detector import Residuals
from platoon_ros.core.health import PLANT_STATUS
from platoon_ros.core.inputs import period_of as grid_period
from platoon_ros.core.network import replay_follower
from platoon_ros.core.scenario import scenario_from_dict
from platoon_ros.graph.errors import GraphError
from platoon_ros.nodes import interfaces as ifc
import yaml

#: diagnostic_msgs/DiagnosticStatus levels by value.
LEVELS = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}


def open_bag(path):
    """
    Return the bag at ``path`` (a rosbag2 directory or one .mcap file).

    Truncated files are recovered (see ``BagReader.recoveries``).
    """
    try:
        return BagReader(path)
    except BagError as exc:
        raise GraphError(str(exc)) from None


def require_topics(bag, topics, purpose):
    """
    Raise a GraphError naming each of ``topics`` that the bag has no message of.

    :param purpose: what they are needed for, e.g. ``'replaying vehicle 2'``.
    """
    missing = [t for t in topics if t not in bag.topics or bag.topics[t].message_count == 0]
    if missing:
        raise GraphError(f'{bag.path}: no messages on {", ".join(missing)}; {purpose} needs '
                         f'{", ".join(topics)} (record the run with `platoon run --record`)')


def recorded_scenario(bag):
    """
    Return the scenario of the run: the last message on /platoon/scenario, validated.

    :raises GraphError: if it is not a YAML mapping; ScenarioError (naming the field) if it does
        not fit the schema.
    """
    require_topics(bag, [ifc.SCENARIO], 'reading the scenario of the run')
    _, message = decoded(bag, [ifc.SCENARIO])[ifc.SCENARIO][-1]
    try:
        raw = yaml.safe_load(message.data)
    except yaml.YAMLError as exc:
        raise GraphError(f'{bag.path}: {ifc.SCENARIO}: not a YAML document ({exc})') from None
    if not isinstance(raw, dict):
        raise GraphError(f'{bag.path}: {ifc.SCENARIO}: expected a YAML mapping (a scenario), got '
                         f'{type(raw).__name__}')
    return scenario_from_dict(raw, source=f'{bag.path} {ifc.SCENARIO}')


def start_time_ns(bag):
    """t0 of the run (ROS time, ns), from /plant/start_time."""
    require_topics(bag, [ifc.START_TIME], 'finding the start of the run')
    _, message = decoded(bag, [ifc.START_TIME])[ifc.START_TIME][-1]
    return ifc.stamp_ns(message.clock)


def recorded_mode(bag):
    """Return the recorded run's mode: lockstep if the bag has the plant's /clock, or realtime."""
    return 'lockstep' if ifc.CLOCK in bag.topics else 'realtime'


def decoded(bag, topics, bar=None):
    """
    Decode every message of ``topics``, in recorded order, in one pass over the bag.

    Returns ``{topic: [(BagMessage, message), ...]}``, an empty list for a topic the bag does not
    have.

    :param bar: a progress bar (tqdm's interface) to count the messages on, or None.
    """
    found = {topic: [] for topic in topics}
    if bar is not None:
        bar.reset(total=sum(bag.topics[t].message_count for t in topics if t in bag.topics))
    for record in bag.messages(topics):
        found[record.topic].append((record, decode(record)))
        if bar is not None:
            bar.update()
    return found


def run_periods(bag, scenario):
    """
    How many control periods the recorded run had.

    ``periods`` of the plant's last status on /diagnostics (``platoon/plant``, which it publishes
    as it ends the run, also at a collision) if the bag holds it, else the scenario's duration in
    periods (a bag cut before the end).
    """
    status = last_statuses(decoded(bag, [ifc.DIAGNOSTICS])[ifc.DIAGNOSTICS]).get('platoon/plant')
    periods = None if status is None else status['values'].get('periods')
    return periods if isinstance(periods, int) else int(
        round(scenario.duration_s / scenario.control_period_s))


class GroundTruth(NamedTuple):
    """
    The ground truth of a run, one row per period from period 0 (the last row: the end of the run).

    ``t`` (s), ``y`` (m) and ``v`` (m/s) of every vehicle, leader first; ``u`` the control each
    vehicle commanded (m/s^2, before the actuator limits; NaN at the last row); ``wall_s`` the log
    time of each row's message (s since the epoch: when the recorder wrote it, in the plant's own
    record when the plant published it); ``warnings`` what is missing.
    """

    t: np.ndarray
    y: np.ndarray
    v: np.ndarray
    u: np.ndarray
    wall_s: np.ndarray
    warnings: list


def ground_truth(bag, messages, scenario, t0_ns, period_ns):
    """
    Return the :class:`GroundTruth` of the decoded /plant/ground_truth ``messages``.

    The :class:`GroundTruth` of the decoded /plant/ground_truth ``messages`` (as :func:`decoded`
    gives them) over the gapless run of periods from period 0.

    The message of period n carries ``position`` y(n), ``velocity`` v(n) and in ``effort`` the
    controls commanded for period n - 1 (NaN at period 0: platoon_ros.nodes.plant), so row n's u is
    the effort of period n + 1's message.

    :raises GraphError: naming the bag and the message if a message does not hold every vehicle of
        the scenario, if period 0 is missing, or if period 0's effort is not NaN (a bag of an older
        plant, whose effort was the applied, clipped u).
    """
    names = [f'vehicle_{k}' for k in range(scenario.n_vehicles)]
    rows = {}
    for record, msg in messages:
        if list(msg.name) != names or not len(msg.position) == len(msg.velocity) == len(
                msg.effort) == len(names):
            raise GraphError(
                f'{bag.path}: {ifc.GROUND_TRUTH} at stamp '
                f'{ifc.stamp_ns(msg.header.stamp) * 1e-9:.3f} s: '
                f'expected position, velocity and effort of {names[0]}..{names[-1]} (the scenario '
                f'has {len(names)} vehicles), got names {list(msg.name)} and {len(msg.position)}, '
                f'{len(msg.velocity)}, {len(msg.effort)} values')
        rows[period_of(msg, t0_ns,
                       period_ns)] = (msg.position, msg.velocity, msg.effort, record.log_time_ns)
    if 0 not in rows:
        raise GraphError(
            f'{bag.path}: {ifc.GROUND_TRUTH} starts at period {min(rows, default=None)}, not 0: '
            'the '
            'recording missed the start of the run (record it with `platoon run --record`)')
    if not all(math.isnan(x) for x in rows[0][2]):
        raise GraphError(
            f'{bag.path}: {ifc.GROUND_TRUTH} of period 0: expected effort NaN (no control before '
            f'the start), got {list(rows[0][2])}: a bag of an older plant, whose effort is the '
            'applied u'
        )
    count = 0
    while count in rows:
        count += 1
    warnings = []
    later = [p for p in rows if p > count]
    if later:
        warnings.append(
            f'{ifc.GROUND_TRUTH}: period {count} is missing but {len(later)} later ones were '
            f'recorded (up to {max(later)}): the recording lost messages; the report covers '
            f'periods 0..{count - 1}')
    t = np.arange(count) * scenario.control_period_s
    y = np.array([rows[p][0] for p in range(count)], dtype=float)
    v = np.array([rows[p][1] for p in range(count)], dtype=float)
    u = np.array([rows[p][2] for p in range(1, count)] + [[math.nan] * len(names)], dtype=float)
    wall_s = np.array([rows[p][3] for p in range(count)]) * 1e-9
    return GroundTruth(t, y, v, u, wall_s, warnings)


class PlantOutput(NamedTuple):
    """
    The plant's own record of a run (its ``output_path``).

    The :class:`GroundTruth` and the values of its final /diagnostics status ``platoon/plant``
    (strings, as published: ``periods``, ``saturated``, ``late_controls`` and ``silent_periods``,
    platoon_ros.nodes.plant).
    """

    truth: GroundTruth
    status: dict

    def per_vehicle(self, key):
        """
        Return a per-vehicle list of the final status as an array.

        A per-vehicle list of the final status (``late_controls``, ``silent_periods``) as an array.
        """
        return np.array(yaml.safe_load(self.status[key]), dtype=int)


def plant_output(path, scenario):
    """
    Read the plant's record at ``path`` of a run of ``scenario``.

    Read the plant's record at ``path`` (a bag: /plant/start_time, /plant/ground_truth every
    period, its final status on /diagnostics) of a run of ``scenario``.

    :raises GraphError: if there is none, or it is not whole: a period missing, no final status, or
        fewer periods than the final status says the run had.
    """
    bag = open_bag(path)
    messages = decoded(bag, [ifc.GROUND_TRUTH, ifc.DIAGNOSTICS])
    require_topics(bag, [ifc.START_TIME, ifc.GROUND_TRUTH, ifc.DIAGNOSTICS],
                   "reading the plant's record")
    truth = ground_truth(bag, messages[ifc.GROUND_TRUTH], scenario, start_time_ns(bag),
                         ifc.seconds_to_ns(scenario.control_period_s))
    status = None
    for _, msg in messages[ifc.DIAGNOSTICS]:
        status = {
            kv.key: kv.value
            for s in msg.status if s.name == PLANT_STATUS for kv in s.values
        } or status
    if status is None or 'periods' not in status:
        raise GraphError(f'{bag.path}: no final {PLANT_STATUS} status on {ifc.DIAGNOSTICS}')
    problems = truth.warnings + list(bag.recoveries)
    if len(truth.t) != int(status['periods']) + 1:
        problems.append(
            f'{len(truth.t)} periods of ground truth, the run had {int(status["periods"]) + 1}')
    if problems:
        raise GraphError(
            f"{bag.path}: the plant's record is not whole: {'; '.join(map(str, problems))}")
    return PlantOutput(truth, status)


def period_of(msg, t0_ns, period_ns):
    """Period index ``n = (stamp - t0) // period`` of a message with a ``header``."""
    return (ifc.stamp_ns(msg.header.stamp) - t0_ns) // period_ns


def last_statuses(messages):
    """
    Return the last status of each name in decoded /diagnostics ``messages``.

    As ``{name: {'stamp_s', 'level', 'message', 'values'}}`` (values as numbers where they parse).
    """
    return {
        name: {
            'stamp_s': ifc.stamp_ns(stamp) * 1e-9,
            'level': LEVELS.get(ord(status.level), str(ord(status.level))),  # a ROS byte field
            'message': status.message,
            'values': {kv.key: _number(kv.value) for kv in status.values},
        }
        for name, (stamp, status) in _last_of_each_name(messages).items()
    }


def status_values(messages):
    """
    Return the key/value pairs of the last status of each name in decoded /diagnostics messages.

    As ``{name: {key: value}}``, the values as text: what ``platoon run`` keeps of each status it
    hears, the input of platoon_ros.core.health.run_health.
    """
    return {name: {kv.key: kv.value for kv in status.values}
            for name, (_, status) in _last_of_each_name(messages).items()}


def _last_of_each_name(messages):
    """Return ``{name: (header stamp, status)}`` of the last status of each name (bag order)."""
    return {status.name: (msg.header.stamp, status)
            for _, msg in messages for status in msg.status}


def _number(text):
    """Return a diagnostic value as an int or a float when it is one, else the text."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


#: The reading topics a follower's law takes, by its reading's key (platoon_ros.core.follower).
READING_TOPICS = {'gap': ifc.GAP, 'rate': ifc.GAP_RATE, 'speed': ifc.SPEED}


def residual_topics(scenario):
    """Return the topics :func:`replayed_residuals` reads: each follower's inputs and control."""
    return [f'{ifc.vehicle_namespace(k)}/{name}' for k in range(1, scenario.n_vehicles)
            for name in (*READING_TOPICS.values(), ifc.PREDECESSOR_CONTROL, ifc.CONTROL)]


def replayed_residuals(scenario, messages, t0_ns, period_ns, rows):
    """
    Return each follower's own-sensor check of every period of a lockstep run, from its bag.

    ``(Residuals, detections, problem)``. A follower publishes its check's residual only in its
    periodic /diagnostics status (every ``diagnostics_period_s``); the per-period trace is computed
    again here from what the bag holds anyway, each follower's readings and the predecessor
    controls and watermarks its relay gave it, by the follower's own core law
    (platoon_ros.core.network.replay_follower): no topic of its own, no cost during the run, and
    exact in lockstep, where the order of those messages decides what the law had at each period.
    The replayed controls are checked against the recorded ones: where one differs (a bag that
    lacks messages) there is no trace, and ``problem`` says why (None when the trace is whole).
    A realtime run's follower stops waiting on the wall clock, which the bag does not hold: the
    caller replays lockstep runs only.

    :param messages: :func:`decoded` messages of at least :func:`residual_topics`.
    :param rows: the run's periods (its ground truth's rows).
    :return: Residuals (rows x followers, m/s^2), per follower ``[(period, residual, threshold)]``
        as the offline simulator gives them, and the problem; (None, None, problem) if any.
    """
    count = scenario.n_vehicles - 1
    residual, threshold = np.full((rows, count), np.nan), np.full((rows, count), np.nan)
    detections = []
    for k in range(1, count + 1):
        space = ifc.vehicle_namespace(k)
        readings = {}
        for key, name in READING_TOPICS.items():
            for _, msg in messages[f'{space}/{name}']:
                n = grid_period(ifc.stamp_ns(msg.header.stamp), t0_ns, period_ns)
                value = msg.range if key == 'gap' else msg.twist.linear.x
                if n is not None:
                    readings.setdefault(n, []).append((key, value))
        link = [(grid_period(ifc.stamp_ns(msg.header.stamp), t0_ns, period_ns), msg.accel.linear.x,
                 msg.header.frame_id == ifc.WATERMARK_FRAME)
                for _, msg in messages[f'{space}/{ifc.PREDECESSOR_CONTROL}']]
        replayed = replay_follower(scenario, k, rows, readings, link)
        published = {period_of(msg, t0_ns, period_ns): msg.accel.linear.x
                     for _, msg in messages[f'{space}/{ifc.CONTROL}']}
        for n, u in sorted(published.items()):
            if 0 <= n < rows and not replayed.u[n] == u:  # NaN: not replayed
                return None, None, (
                    f"vehicle_{k}'s law replayed over its recorded inputs gives "
                    f'{float(replayed.u[n])!r} m/s^2 at period {n}, it published {u!r}')
        residual[:, k - 1], threshold[:, k - 1] = replayed.residual_mps2, replayed.threshold_mps2
        detections.append(replayed.detections)
    return Residuals(residual, threshold), detections, None


def bag_residuals(bag, scenario, rows):
    """Return :func:`replayed_residuals` of the bag of a lockstep run of ``rows`` periods."""
    messages = decoded(bag, residual_topics(scenario))
    return replayed_residuals(scenario, messages, start_time_ns(bag),
                              ifc.seconds_to_ns(scenario.control_period_s), rows)
