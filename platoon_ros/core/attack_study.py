"""
The attack study: every attack of a suite against the undefended and the defended law, offline.

Each row is the scenario with one :class:`~platoon_ros.core.attack.Attack` on follower ``link``'s
incoming link, its sensors given the study's noise (:data:`STUDY_NOISE` unless the caller gives
another), and the own-sensor check off (undefended) or on (defended, ``follower.detector``); it
runs in :func:`~platoon_ros.core.simulator.simulate_sampled`, whose emulated links forge as the
lockstep relays do (so ``platoon run`` of the same scenario gives the same row).

A runner (:func:`run_study`'s ``runner``) may run each row another way: ``platoon attack --ros``
runs them through the ROS graph in lockstep (platoon_ros.graph.run), which gives the same rows; the
row says how it ran (``runner``).

A row (:class:`Outcome`): collision (and when), the smallest physical gap from the attack's start
on (m), the detection delay (s: the first detection at the attacked follower at or after the
start, minus the start; None if none), and the false alarms (detections at another follower, or
at the attacked one before the start). :func:`false_alarms` counts the detections of the defended
law on clean scenarios over several noise seeds.
"""
from dataclasses import dataclass, replace

import numpy as np
from platoon_ros.core.attack import Attack, KINDS
from platoon_ros.core.detector import detector_speed_std
from platoon_ros.core.sensors import SensorNoise
from platoon_ros.core.simulator import simulate_sampled

#: The reading noise of the study (m, m/s, m/s): the paper's scenarios have none.
STUDY_NOISE = SensorNoise(gap_std_m=0.02, rel_speed_std_mps=0.02, speed_std_mps=0.02)
#: Each kind's ``value`` in the default suite: bias (m/s^2), scale (factor), ramp (m/s^3),
#: collision (m/s^2: large enough to beat the potential's barrier in one period, docs/attacks.md).
SUITE_VALUES = {'bias': 2.0, 'scale': 1.1, 'ramp': 0.5, 'replay': 0.0, 'freeze': 0.0,
                'collision': 1e6}
#: The default suite's replay lag (s).
SUITE_LAG_S = 10.0


def suite(kinds=KINDS, link=3, start_s=20.0, duration_s=10.0, lag_s=SUITE_LAG_S):
    """Return one :class:`Attack` of each kind in ``kinds``, with the suite's values."""
    unknown = [kind for kind in kinds if kind not in KINDS]
    if unknown:
        raise ValueError(f'kinds: expected some of {KINDS}, got {unknown}')
    return [Attack(kind=kind, link=link, start_s=start_s, duration_s=duration_s,
                   value=SUITE_VALUES[kind], lag_s=lag_s) for kind in kinds]


def with_noise(scenario, noise, seed=None):
    """
    Return ``scenario`` with the reading noise ``noise`` (and seed ``seed``, if given).

    The detector's speed-estimate std follows the noise (core.detector.detector_speed_std).
    """
    options = replace(scenario.options, detector_speed_std_mps=detector_speed_std(noise))
    return replace(scenario, sensors=noise, options=options,
                   seed=scenario.seed if seed is None else int(seed))


def study_scenario(scenario, attack, defended):
    """``scenario`` under ``attack`` (None: clean), with the own-sensor check on or off."""
    return replace(scenario, attacks=() if attack is None else (attack, ),
                   options=replace(scenario.options, detector=bool(defended)))


@dataclass(frozen=True)
class Outcome:
    """One row of the study (module docstring); times in s, gaps in m."""

    scenario: str
    attack: str
    defended: bool
    collision: bool
    collision_time_s: float | None
    min_gap_m: float
    detection_delay_s: float | None
    detections: int
    false_alarms: int
    runner: str = 'offline'


def outcome(scenario, attack, defended, result, runner='offline'):
    """
    Return the :class:`Outcome` of ``result``, the run of ``study_scenario(...)``.

    ``runner``: how it ran (the runner's ``name``).
    """
    start_s = 0.0 if attack is None else attack.start_s
    after = result.t >= start_s - 1e-9
    gaps = result.gaps_m[after]
    min_gap = float(np.nanmin(gaps)) if gaps.size else float('nan')
    period = scenario.control_period_s
    detections = result.extra.get('detections') or [[] for _ in range(scenario.n_followers)]
    link = None if attack is None else attack.link
    delay, false = None, 0
    for k, found in enumerate(detections, start=1):
        for n, _, _ in found:
            if k == link and n * period >= start_s - 1e-9:
                if delay is None:
                    delay = n * period - start_s
            else:
                false += 1
    return Outcome(scenario=scenario.name, attack='none' if attack is None else attack.kind,
                   defended=bool(defended), collision=bool(result.collision),
                   collision_time_s=float(result.collision_time_s) if result.collision else None,
                   min_gap_m=min_gap, detection_delay_s=delay,
                   detections=sum(len(found) for found in detections), false_alarms=false,
                   runner=runner)


def offline_runner(scenario):
    """Run one row offline: :func:`~platoon_ros.core.simulator.simulate_sampled`."""
    return simulate_sampled(scenario)


offline_runner.name = 'offline'


def run_study(scenario, attacks, progress=None, runner=offline_runner):
    """
    Return the outcomes and results of every attack, undefended then defended.

    ``[(Outcome, SimResult), ...]`` in the order attack 1 undefended, attack 1 defended, ...

    :param scenario: the (noisy) scenario the attacks are added to (its own attacks are replaced).
    :param attacks: the :class:`Attack` s.
    :param progress: called once per run done, or None.
    :param runner: runs one row's scenario, returning its SimResult (with ``extra['detections']``
        when the check is on); its ``name`` attribute goes into the row (default: offline).
    """
    rows = []
    name = getattr(runner, 'name', 'custom')
    for attack in attacks:
        for defended in (False, True):
            variant = study_scenario(scenario, attack, defended)
            result = runner(variant)
            rows.append((outcome(variant, attack, defended, result, name), result))
            if progress is not None:
                progress()
    return rows


def false_alarms(scenarios, seeds, noise=STUDY_NOISE, progress=None):
    """
    Return ``{scenario name: [detections per seed]}`` of the defended law without attacks.

    Each scenario (the paper's law only) with ``noise`` and each seed of ``seeds``.
    """
    counts = {}
    for scenario in scenarios:
        for seed in seeds:
            variant = study_scenario(with_noise(scenario, noise, seed), None, True)
            result = simulate_sampled(variant)
            counts.setdefault(scenario.name, []).append(
                sum(len(found) for found in result.extra['detections']))
            if progress is not None:
                progress()
    return counts
