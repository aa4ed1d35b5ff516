"""The protocol between a vehicle node and the plant, as rules: what a control must be.

Every vehicle node, built in or external (docs/controller_contract.md), answers each control
period n with one control on its ``control`` topic, stamped with the sample time ``t_n = t0 + n *
period`` of the readings it was computed from, with a finite value. The plant refuses any other
control (:func:`control_fault`): in lockstep it ends the run at once, naming the vehicle and the
fault (the period cannot be stepped without a valid control), in realtime it counts the control as
refused and the watchdog treats the vehicle as it treats one that sent nothing
(platoon_ros.core.watchdog). ``platoon check`` judges a node's whole run by the same rules
(:func:`judge_run`).
"""
import math
from typing import NamedTuple

from platoon_ros.core.inputs import period_of

#: Why the plant refuses a control (the keys of its ``refused_controls`` counts), with what the
#: node should do instead.
CONTROL_FAULTS = {
    'off_grid': 'its stamp is not a sample time t0 + n * period: stamp each control with the '
                'header.stamp of the readings it was computed from, never with the own clock',
    'ahead': 'its stamp is of a period whose readings have not been published: answer the '
             'period of the readings, once they are in',
    'non_finite': 'its value is not finite: publish a finite control (a braking command when the '
                  'law fails)',
}


def control_fault(stamp_ns: int, value: float, t0_ns: int, period_ns: int,
                  current_period: int) -> str | None:
    """Why the plant refuses a control, or None if it takes it.

    :param stamp_ns: the control's ``header.stamp`` (ns).
    :param value: its ``accel.linear.x`` (m/s^2).
    :param t0_ns: the run's start time (ns).
    :param period_ns: the control period (ns).
    :param current_period: the newest period whose readings the plant has published.
    :return: a key of :data:`CONTROL_FAULTS`, or None. A control of an earlier period is not a
        fault here: it is late (realtime) or a copy (lockstep), and the plant ignores it.
    """
    n = period_of(stamp_ns, t0_ns, period_ns)
    if n is None:
        return 'off_grid'
    if n > current_period:
        return 'ahead'
    if not math.isfinite(value):
        return 'non_finite'
    return None


def fault_text(vehicle: int, stamp_ns: int, value: float, fault: str) -> str:
    """One line naming a refused control and what the node should do instead."""
    return (f'vehicle {vehicle} sent a control stamped {stamp_ns} ns with value {value!r}, '
            f'refused ({fault}): {CONTROL_FAULTS[fault]}')


class ProtocolCheck(NamedTuple):
    """The verdict of one protocol rule on one run: ``passed`` and, if not, ``reason``."""

    rule: str
    passed: bool
    reason: str
