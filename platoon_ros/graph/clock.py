"""
The run monitor's clock and progress: the plant's current period, and a progress bar moved to it.

In lockstep the period comes from /clock (the plant's sim time), in realtime from the plant's
status on /diagnostics (once a second of run time).
"""
import time

from platoon_ros.core.health import PLANT_STATUS


class Clock:
    """
    The plant's sim time as last heard on /clock, best effort, the newest tick only.

    So that it never holds the plant back.

    :param node: the run monitor's rclpy node.
    :param diagnostics: the monitor's :class:`~platoon_ros.graph.diagnostics.Diagnostics`, for the
        plant's period in realtime.
    """

    def __init__(self, node, diagnostics):
        from platoon_ros.nodes import _cdr
        from platoon_ros.nodes import interfaces as ifc
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        self._stamp_ns, self._ifc, self._diagnostics = _cdr.stamp_ns, ifc, diagnostics
        self.clock_ns = None
        newest = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        node.create_subscription(ifc.MESSAGE_TYPES[ifc.CLOCK], ifc.CLOCK, self._on_clock,
                                 newest, raw=True)

    def _on_clock(self, data):
        self.clock_ns = self._stamp_ns(data)

    def period(self, period_s):
        """Return the plant's current period as last heard (control period ``period_s``, s)."""
        if self.clock_ns is not None:
            return self.clock_ns // self._ifc.seconds_to_ns(period_s)
        period = (self._diagnostics.statuses.get(PLANT_STATUS) or {}).get('period')
        return None if period is None else int(period)


def showing(watch, clock, bar, period_s):
    """
    Return a step of ``launcher.wait``: ``watch``, then ``bar`` moved to the plant's period.

    With the real-time factor since the first period seen (run time over wall time: the start-up
    left out).

    :param bar: a progress bar with tqdm's interface (``n``, ``update``, ``set_postfix_str``).
    :param period_s: the control period (s).
    """
    first = None  # (period, monotonic s) when the run was first seen going

    def step(duration_s):
        nonlocal first
        watch(duration_s)
        period = clock.period(period_s)
        if period is None or period <= bar.n:
            return
        now = time.monotonic()
        if first is None:
            first = (period, now)
        elif now > first[1]:
            factor = (period - first[0]) * period_s / (now - first[1])
            bar.set_postfix_str(f'real-time factor {factor:.2f}', refresh=False)
        bar.update(period - bar.n)
    return step
