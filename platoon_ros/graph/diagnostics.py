"""
The run monitor's diagnostics: the last /diagnostics status of each node of the run.

And each follower's own-sensor detections, from the statuses that report them.
"""
import math


class Diagnostics:
    """
    Keeps the last status of each name on /diagnostics in :attr:`statuses`.

    ``statuses``: name (``platoon/plant``, ``platoon/vehicle_1``...) -> its key/value pairs, as
    text; what the run's health is computed from (platoon_ros.core.health).

    ``detections``: name -> the own-sensor detections its statuses reported, ``[(period, residual
    (m/s^2), threshold (m/s^2))]`` in order (:meth:`detections_of`).

    ``settled``: with ``settle_period`` set (a period index), name -> the first status of that name
    whose ``period`` is at least it: the counts of a run's start, which a warm-up leaves out of its
    own (platoon_ros.graph.pace).

    :param node: the run monitor's rclpy node.
    """

    def __init__(self, node):
        from platoon_ros.nodes import interfaces as ifc
        self.statuses = {}
        self.detections = {}
        self.settle_period = None
        self.settled = {}
        node.create_subscription(ifc.MESSAGE_TYPES[ifc.DIAGNOSTICS], ifc.DIAGNOSTICS,
                                 self._on_diagnostics, ifc.DIAGNOSTICS_QOS)

    def _on_diagnostics(self, msg):
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            self.statuses[status.name] = values
            if (self.settle_period is not None and status.name not in self.settled
                    and _period(values) >= self.settle_period):
                self.settled[status.name] = values
            found = detections_of(values)
            if found is not None:
                seen = self.detections.setdefault(status.name, [])
                if not seen or seen[-1][0] < found[0]:
                    seen.append(found)


def _period(values):
    """Return a status's ``period`` as an int, -1 if it has none that is one."""
    try:
        return int(values.get('period', -1))
    except ValueError:
        return -1


def detections_of(values):
    """
    Return the newest detection a follower's status reports, ``(period, residual, threshold)``.

    None if it reports none (no ``detector_last_detection_period`` >= 0). A follower publishes its
    status at once when its mode changes, as it does at a detection (it drops the feed-forward), so
    each detection is reported in the status of its own period, with its residual and threshold
    (the check's values of that period: NaN if the status is of a later period). A detection while
    the follower is autonomous already (a lost link) changes no mode: it is reported by the next
    periodic status, within ``diagnostics_period_s`` (and lost if the run ends first); the next
    detection can only come ``detector_recovery_s`` later (5 s, longer than the 1 s period).
    """
    period = int(values.get('detector_last_detection_period', -1))
    if period < 0:
        return None
    own = int(values.get('period', -1)) == period + 1  # published right after period `period`
    residual, threshold = (float(values.get(name, math.nan)) if own else math.nan
                           for name in ('detector_residual_mps2', 'detector_threshold_mps2'))
    return period, residual, threshold


def refused_messages(statuses):
    """
    Return how many messages each node refused from publishers outside the run's plan.

    ``{status name: count}`` of the nodes that refused any (platoon_ros.nodes.admission), from the
    last statuses of :class:`Diagnostics`: the plant's ``foreign_controls`` (a list per vehicle),
    a follower's ``foreign_<link topic>``.
    """
    refused = {}
    for name, values in statuses.items():
        count = 0
        for key, value in values.items():
            if key == 'foreign_controls':
                count += sum(int(n) for n in value.strip('[]').split(',') if n.strip())
            elif key.startswith('foreign_'):
                count += int(value)
        if count:
            refused[name] = count
    return refused
