"""
The health of a run through the ROS graph: what degraded, counted from the nodes' own statuses.

A realtime run can degrade where the offline simulation cannot: a follower without its
predecessor's control in time holds the newest one or drives autonomously
(platoon_ros.core.follower), the plant's watchdog brakes a silent vehicle, a relay delivers a
message after its due time, a control reaches the plant after its period (the previous one is
applied again). Each node counts these on /diagnostics (docs/interfaces.md); :func:`run_health`
adds up the last status each node published, so ``platoon run`` can say on stdout whether the run
was the run the scenario describes.

The counts of a follower and of a relay are those of its last status, published every second of
run time and at each mode change: events of the last second of a run may be left out of them, but a
follower that is still degraded at the end says so by its mode. The plant's come from its final
status.
"""
import ast
from collections.abc import Mapping
from dataclasses import dataclass, field

from platoon_ros.core.delay import parse_link_status

#: Status names on /diagnostics (interfaces.DIAGNOSTICS).
PLANT_STATUS = 'platoon/plant'
VEHICLE_STATUS = 'platoon/vehicle_{k}'
LINK_PREFIXES = ('platoon/link_', 'platoon/leader_control_', 'platoon/leader_speed_')


@dataclass(frozen=True)
class RunHealth:
    """
    What degraded in a run; every count is in control periods (or messages) and names its vehicles.

    :param held: follower -> periods it used a held predecessor control.
    :param autonomous: follower -> periods it drove autonomously.
    :param braked: vehicle -> periods the plant's watchdog applied the fail-safe control to it.
    :param late: link status name -> messages the relay delivered after their due time.
    :param missed: vehicle -> periods whose control did not reach the plant in time.
    :param degraded_modes: follower -> its mode at its last status, if not cooperative.
    :param detections: follower -> times its own-sensor check distrusted ``u_{k-1}``
        (``detector_detections``, platoon_ros.core.detector).
    :param missing: the statuses that never came (the health of those nodes is unknown).
    """

    held: dict = field(default_factory=dict)
    autonomous: dict = field(default_factory=dict)
    braked: dict = field(default_factory=dict)
    late: dict = field(default_factory=dict)
    missed: dict = field(default_factory=dict)
    degraded_modes: dict = field(default_factory=dict)
    missing: tuple = ()
    detections: dict = field(default_factory=dict)

    @property
    def degraded(self) -> bool:
        """Whether anything degraded, or a node's health is unknown."""
        return bool(self.held or self.autonomous or self.braked or self.late or self.missed
                    or self.degraded_modes or self.missing or self.detections)

    def as_dict(self) -> dict:
        """
        Return the health as JSON-ready values.

        Totals and, per kind, the counts by vehicle (or link).
        """
        return {
            'degraded': self.degraded,
            'held_periods': sum(self.held.values()),
            'autonomous_periods': sum(self.autonomous.values()),
            'watchdog_braked_periods': sum(self.braked.values()),
            'late_link_messages': sum(self.late.values()),
            'missed_control_periods': sum(self.missed.values()),
            'held_by_vehicle': _keys_str(self.held),
            'autonomous_by_vehicle': _keys_str(self.autonomous),
            'watchdog_braked_by_vehicle': _keys_str(self.braked),
            'late_by_link': dict(self.late),
            'missed_by_vehicle': _keys_str(self.missed),
            'degraded_modes': _keys_str(self.degraded_modes),
            'missing_statuses': list(self.missing),
            'detections': sum(self.detections.values()),
            'detections_by_vehicle': _keys_str(self.detections)
        }


def run_health(statuses: Mapping[str, Mapping[str, str]], n_vehicles: int) -> RunHealth:
    """
    Add up what degraded in a run from the last /diagnostics status of each of its nodes.

    Parameters
    ----------
    statuses
        Status name -> its key/value pairs (strings, as on /diagnostics): ``platoon/plant``
        (``late_controls`` and ``silent_periods``, a list per vehicle), ``platoon/vehicle_<k>``
        (``predecessor_held``, ``predecessor_autonomous``, ``mode``, ``detector_detections``
        with the own-sensor check on), and each link's
        ``platoon/link_<j>_<k>`` / ``platoon/leader_*`` (``late``).
    n_vehicles
        Vehicles of the run, leader included.

    Returns
    -------
    RunHealth
        Only what is non-zero is listed; a status that never came is in ``missing``.

    Raises
    ------
    ValueError
        naming the status and key whose value is not a count.

    """
    expected = [PLANT_STATUS] + [VEHICLE_STATUS.format(k=k) for k in range(n_vehicles)]
    missing = tuple(name for name in expected if name not in statuses)
    plant = statuses.get(PLANT_STATUS, {})
    held, autonomous, modes, detections = {}, {}, {}, {}
    for k in range(1, n_vehicles):
        name = VEHICLE_STATUS.format(k=k)
        values = statuses.get(name, {})
        held[k] = _count(values, 'predecessor_held', name)
        autonomous[k] = _count(values, 'predecessor_autonomous', name)
        detections[k] = _count(values, 'detector_detections', name)
        if values.get('mode', 'cooperative') != 'cooperative':
            modes[k] = values['mode']
    late = {
        name: _link_late(values, name)
        for name, values in statuses.items() if name.startswith(LINK_PREFIXES)
    }
    return RunHealth(held=_nonzero(held), autonomous=_nonzero(autonomous),
                     braked=_nonzero(_per_vehicle(plant, 'silent_periods',
                                                  n_vehicles)), late=_nonzero(late),
                     missed=_nonzero(_per_vehicle(plant, 'late_controls', n_vehicles)),
                     degraded_modes=modes, missing=missing, detections=_nonzero(detections))


def _link_late(values: Mapping[str, str], name: str) -> int:
    """
    Return the ``late`` count of a link's status.

    Read as every reader of it reads it (core.delay).
    """
    try:
        return parse_link_status(values).counts['late']
    except ValueError as error:
        raise ValueError(f'{name}: {error}') from None


def _count(values: Mapping[str, str], key: str, name: str) -> int:
    try:
        return int(values.get(key, '0'))
    except ValueError:
        raise ValueError(f'{name}: {key}: expected a count, got {values[key]!r}') from None


def _per_vehicle(values: Mapping[str, str], key: str, n_vehicles: int) -> dict:
    """``{k: count}`` of a per-vehicle list such as ``'[0, 3, 0]'``."""
    if key not in values:
        return {}
    try:
        counts = ast.literal_eval(values[key])
        if len(counts) != n_vehicles or not all(isinstance(c, int) for c in counts):
            raise ValueError
    except (ValueError, SyntaxError, TypeError):
        raise ValueError(
            f'{PLANT_STATUS}: {key}: expected {n_vehicles} counts, got {values[key]!r}') from None
    return dict(enumerate(counts))


def _nonzero(counts: Mapping) -> dict:
    return {key: count for key, count in counts.items() if count}


def _keys_str(counts: Mapping) -> dict:
    return {str(key): value for key, value in counts.items()}
