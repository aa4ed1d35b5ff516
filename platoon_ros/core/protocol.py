"""
The protocol between a vehicle node and the plant, as rules: what a control must be.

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
    """
    Say why the plant refuses a control, or None if it takes it.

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
    """Name a refused control and what the node should do instead, in one line."""
    return (f'vehicle {vehicle} sent a control stamped {stamp_ns} ns with value {value!r}, '
            f'refused ({fault}): {CONTROL_FAULTS[fault]}')


class ProtocolCheck(NamedTuple):
    """The verdict of one protocol rule on one run: ``passed``, and ``reason`` says why."""

    rule: str
    passed: bool
    reason: str


class Observation(NamedTuple):
    """
    What ``platoon check`` saw of one external vehicle during one run; times on one clock (ns).

    :param period_ns: the control period (ns).
    :param delay_periods: theta in periods: period n uses the predecessor control of n - this.
    :param last_period: the run's last period (``N - 1``).
    :param t0_ns: the run's start time (ns), None if it never started.
    :param readings: period -> when its readings (the last of them) were seen.
    :param controls: ``(stamp_ns, value, seen_ns)`` of every control the node published.
    :param samples: period -> when the predecessor control of that period was delivered to it.
    :param watermarks: ``(stamp_ns, seen_ns)`` of every watermark delivered to it.
    :param ready: whether the node said it was ready for the run.
    :param left: whether it left within the time allowed after the run's end.
    :param outcome: how the run ended: empty when the plant completed it, else its error.
    """

    period_ns: int
    delay_periods: int
    last_period: int
    t0_ns: int | None
    readings: dict
    controls: list
    samples: dict
    watermarks: list
    ready: bool
    left: bool
    outcome: str


#: The rules :func:`judge_run` applies, in order, with what each means.
RULES = {
    'ready': 'published its model and said on /platoon/ready that it is ready for the run',
    'answered_every_period': 'one control for every period whose readings were published',
    'stamps_on_grid': 'every control stamped t0 + n * period, of a period whose readings it had',
    'one_per_period': 'never two controls for one period',
    'finite_controls': 'no NaN or infinite control',
    'missing_samples': 'decided each period whose predecessor sample was missing at its watermark',
    'after_end': 'no control after the last period, and left within the time allowed',
}


def _periods_text(periods, period_ns, limit=3):
    shown = ', '.join(f'{n} (t = {n * period_ns * 1e-9:.2f} s)' for n in periods[:limit])
    return shown + (f' and {len(periods) - limit} more' if len(periods) > limit else '')


def judge_run(obs: Observation) -> list[ProtocolCheck]:
    """Judge one run of an external vehicle by every rule of :data:`RULES`, in order."""
    if not obs.ready or obs.t0_ns is None:
        reason = ('not ready' if not obs.ready else 'ready, but the run never started') + (
            f': {obs.outcome}' if obs.outcome else '')
        return [ProtocolCheck('ready', bool(obs.ready), reason)] + [
            ProtocolCheck(rule, False, 'not judged: the node never took part')
            for rule in list(RULES)[1:]]
    checks = [ProtocolCheck('ready', True, 'ready')]
    by_period, faults, duplicates = {}, {}, []
    published = sorted(obs.readings)
    newest = published[-1] if published else -1
    for stamp, value, seen in obs.controls:
        n = period_of(stamp, obs.t0_ns, obs.period_ns)
        fault = control_fault(stamp, value, obs.t0_ns, obs.period_ns, newest)
        if fault == 'off_grid' or fault == 'ahead':
            faults.setdefault(fault, []).append(stamp)
            continue
        if n in by_period:
            duplicates.append(n)
        by_period.setdefault(n, (value, seen))
    unanswered = [n for n in published if n not in by_period]
    if unanswered:
        end = f'; the run ended: {obs.outcome}' if obs.outcome else ''
        reason = f'no control for period {_periods_text(unanswered, obs.period_ns)}{end}'
    elif obs.outcome:
        reason = f'the run ended after {len(published)} periods: {obs.outcome}'
    else:
        reason = f'{len(published)} periods, each answered'
    checks.append(ProtocolCheck('answered_every_period', not unanswered and not obs.outcome,
                                reason))
    if faults:
        reason = '; '.join(f'{len(stamps)} controls {fault} (first stamped {stamps[0]} ns): '
                           f'{CONTROL_FAULTS[fault]}' for fault, stamps in faults.items())
    else:
        reason = 'every stamp a sample time of a published period'
    checks.append(ProtocolCheck('stamps_on_grid', not faults, reason))
    checks.append(ProtocolCheck(
        'one_per_period', not duplicates,
        f'two or more controls for period {_periods_text(sorted(set(duplicates)), obs.period_ns)}'
        if duplicates else 'one control per period'))
    bad = sorted(n for n, (value, _) in by_period.items() if not math.isfinite(value))
    checks.append(ProtocolCheck(
        'finite_controls', not bad,
        f'non-finite control for period {_periods_text(bad, obs.period_ns)}: '
        f'{CONTROL_FAULTS["non_finite"]}' if bad else 'every control finite'))
    checks.append(_missing_samples(obs, published, by_period))
    after = [stamp for stamp, _, _ in obs.controls
             if period_of(stamp, obs.t0_ns, obs.period_ns) is not None
             and period_of(stamp, obs.t0_ns, obs.period_ns) > obs.last_period]
    problems = []
    if after:
        problems.append(f'{len(after)} controls stamped after the last period {obs.last_period}')
    if not obs.left:
        problems.append('still running after the run ended: a node must leave when /platoon/run '
                        'says ended')
    checks.append(ProtocolCheck('after_end', not problems, '; '.join(problems) or 'left in time'))
    return checks


def _missing_samples(obs, published, by_period):
    """
    Judge the ``missing_samples`` rule.

    Every period whose predecessor sample had not come when the relay's watermark for it did must
    still be answered.
    """
    if not obs.watermarks:
        return ProtocolCheck('missing_samples', True, 'not exercised: no sample was missing')
    marks = sorted(obs.watermarks)
    missing, undecided = [], []
    for n in published:
        needed = n - obs.delay_periods
        t_n = obs.t0_ns + n * obs.period_ns
        mark = next((seen for stamp, seen in marks if stamp >= t_n), None)
        if needed < 0 or mark is None:
            continue
        delivered = obs.samples.get(needed)
        if delivered is not None and delivered <= mark:
            continue
        missing.append(n)
        if n not in by_period:
            undecided.append(n)
    if undecided:
        return ProtocolCheck('missing_samples', False, (
            f'period {_periods_text(undecided, obs.period_ns)}: its predecessor sample was '
            'missing and the watermark said it would not come, but no control followed: decide '
            'without the sample at the watermark'))
    return ProtocolCheck('missing_samples', True,
                         f'{len(missing)} periods decided without their sample at the watermark'
                         if missing else 'not exercised: no sample was missing')


def latency_s(obs: Observation):
    """Return the time from readings to control (s) of every answered period, in order."""
    if obs.t0_ns is None:
        return []
    seen = {}
    for stamp, _, at in obs.controls:
        n = period_of(stamp, obs.t0_ns, obs.period_ns)
        if n is not None and n in obs.readings and n not in seen:
            seen[n] = (at - obs.readings[n]) * 1e-9
    return [seen[n] for n in sorted(seen)]
