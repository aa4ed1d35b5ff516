"""
Scenarios: one YAML schema for every experiment, validated with errors that name the field.

A scenario file (config/scenarios/*.yaml) holds::

    name, description, duration_s, control_period_s, theta_s, history, seed and
    integration_substeps (PlantSettings) vehicles:  count, gamma, drag, initial_gap_m,
    initial_speed_mps, outside limits:    the settings of ActuatorLimits (platoon_ros.core.plant)
    follower:  beta and the settings of FollowerGains, ControlTerms, FollowerOptions leader:
    profile, gear_ratio, wheel_radius_m and the profile's own fields (LeaderProfile) sensors:   the
    settings of SensorNoise (platoon_ros.core.sensors) links:     the settings of LinkConfig
    (platoon_ros.core.delay) controller: law (paper, acc, ploeg, path) and the baselines' gains:
    acc, ploeg, path mappings plant:     actuation_lag_s (PlantSettings) events:    a list of lane
    events, ``{at_s, leave: K}`` or ``{at_s, merge: K, behind: J}`` (platoon_ros.core.lane);
    ``vehicles.outside`` lists the vehicles outside the lane at t = 0 manoeuvres: name -> a leader
    mapping (alternative leader inputs, ``platoon compare --leader``)
    attacks:   a list of attacks on the links' values, ``{kind, link, start_s, duration_s, value,
    lag_s, noise_std_mps2}`` (platoon_ros.core.attack)

``extends: other_name`` starts from another scenario and overrides the keys given (mappings merge,
everything else is replaced): ``other_name.yaml`` next to the file if there is one, else in the
library directories the caller names (the package's config/scenarios for the ``platoon`` command).
Per-vehicle values (gamma, drag, speeds: n + 1, leader first; gaps and beta: one per follower) take
a number for all or a list. ``initial_gap_m: equilibrium`` starts every follower at its law's
desired gap: the potential's minimum (as a regulated gap, see :mod:`platoon_ros.core.measurements`)
for the paper's law, :func:`~platoon_ros.core.baselines.desired_gap` at the initial speed for the
baselines. ``links`` configures the delay relays of the ROS graph (default: a constant delay of
theta_s); the offline simulator applies exactly theta_s, which the compensated law also sees
through a jittering link as long as no delay exceeds theta_s, and ignores the link faults
(core.delay), which only the relays apply. docs/scenarios.md documents every field.
"""
from dataclasses import dataclass, field, replace
import math
from pathlib import Path

import numpy as np
from platoon_ros.core.attack import Attack
from platoon_ros.core.baselines import ControllerConfig, desired_gap, GAIN_SECTIONS, LAWS
from platoon_ros.core.controller import ControlTerms, FollowerGains
from platoon_ros.core.delay import LinkConfig
from platoon_ros.core.detector import detector_speed_std
from platoon_ros.core.fields import bounds, key, setting, settings
from platoon_ros.core.follower import FollowerOptions
from platoon_ros.core.lane import Lane, LaneEvent, LEAVE, MERGE
from platoon_ros.core.leader import LeaderProfile, PROFILE_FIELDS, PROFILES
from platoon_ros.core.measurements import initial_regulated_gap
from platoon_ros.core.plant import ActuatorLimits
from platoon_ros.core.potential import equilibrium_gap
from platoon_ros.core.sensors import SensorNoise
from platoon_ros.core.timing import duration_problem, Timing
from platoon_ros.core.vehicle_model import lipschitz_constant, VehicleModel
import yaml


@dataclass(frozen=True)
class PlantSettings:
    """
    The plant's settings besides its limits (ActuatorLimits) and noise (SensorNoise).

    ``integration_substeps`` and ``seed`` (top-level keys of the scenario) and ``actuation_lag_s``
    (``plant.actuation_lag_s``); the Scenario holds them as its fields of the same names, the plant
    node declares them as parameters.
    """

    integration_substeps: int = setting(1, 'RK4 steps per control period', minimum=1,
                                        maximum=10_000)
    actuation_lag_s: float = setting(0.0, 'first-order actuation lag tau (s; 0: none)',
                                     minimum=0.0)
    seed: int = setting(
        0, 'seed of the sensor noise (the links derive theirs from it: seed*1000 + k)', minimum=0,
        maximum=2**31 - 1)


class ScenarioError(ValueError):
    """A scenario that does not fit the schema: ``field`` is the dotted path of the bad entry."""

    def __init__(self, source, field, message):
        self.source = source
        self.field = field
        self.message = message
        super().__init__(f'{source}: {field}: {message}')


@dataclass(frozen=True)
class Scenario:
    """
    A validated scenario.

    Arrays run leader first (n + 1 vehicles, n followers).
    """

    name: str
    description: str
    seed: int
    duration_s: float
    control_period_s: float
    theta_s: float
    delay_periods: int
    history: str
    integration_substeps: int
    model: VehicleModel
    initial_gaps_m: np.ndarray
    initial_speeds_mps: np.ndarray
    limits: ActuatorLimits
    gains: FollowerGains
    terms: ControlTerms
    options: FollowerOptions
    leader: LeaderProfile
    sensors: SensorNoise
    links: LinkConfig
    controller: ControllerConfig = ControllerConfig()
    actuation_lag_s: float = PlantSettings.actuation_lag_s
    manoeuvres: dict = field(default_factory=dict)
    outside: tuple = ()
    events: tuple = ()
    attacks: tuple = ()

    @property
    def v_max_mps(self):
        """Speed bound of Theorem 1's Lipschitz-like condition (m/s)."""
        return self.options.v_max_mps

    @property
    def hold_limit_s(self):
        """Oldest a held predecessor control may be before the autonomous law takes over (s)."""
        return self.options.hold_limit_s

    @property
    def fallback_margin_m(self):
        """How much larger the autonomous law's equilibrium gap is (m)."""
        return self.options.fallback_margin_m

    @property
    def n_vehicles(self):
        """Return number of vehicles, leader included."""
        return self.initial_speeds_mps.shape[0]

    @property
    def n_followers(self):
        """Return number of followers."""
        return self.n_vehicles - 1

    @property
    def equilibrium_gap_m(self):
        """Regulated gap at the potential's minimum (m)."""
        return float(equilibrium_gap(self.gains.potential_c, self.gains.sigma))

    @property
    def has_lane_events(self):
        """Return True when the lane order is not the index order for the whole run."""
        return bool(self.events or self.outside)

    def initial_positions_m(self):
        """
        Positions at t = 0 (m): the leader at 0, each follower its gap behind its predecessor.

        With vehicles outside the lane, each lane vehicle is its gap behind the lane vehicle ahead
        of it, and an outside vehicle k its gap behind the lane vehicle before it in index order.
        """
        if not self.outside:
            return -np.concatenate(([0.0], np.cumsum(self.initial_gaps_m)))
        return scenario_positions(self.initial_gaps_m, self.outside, self.n_vehicles)

    def follower_models(self):
        """``(own, predecessor)`` VehicleModels of followers 1..n."""
        own = VehicleModel(self.model.gamma[1:], self.model.drag[1:])
        predecessor = VehicleModel(self.model.gamma[:-1], self.model.drag[:-1])
        return own, predecessor

    def alphas(self):
        """Lipschitz-like constants ``alpha_k = 2*drag_k*v_max`` (1/s) of every vehicle."""
        return lipschitz_constant(self.model.drag, self.v_max_mps)

    def with_duration(self, duration_s):
        """Return the same scenario with another duration (s)."""
        problem = duration_problem(duration_s, self.control_period_s)
        if problem is not None:
            raise ScenarioError(self.name, 'duration_s', problem)
        return replace(self, duration_s=float(duration_s))


#: The top-level keys of Timing's settings (the mode and the pace are the run's, not the
#: scenario's).
_TIMING_KEYS = ('control_period_s', 'theta_s', 'history')
_TOP_KEYS = {
    'name', 'description', 'extends', 'seed', 'duration_s', 'control_period_s', 'theta_s',
    'history', 'integration_substeps', 'vehicles', 'limits', 'follower', 'leader', 'sensors',
    'links', 'controller', 'plant', 'manoeuvres', 'events', 'attacks'
}
_VEHICLE_KEYS = {'count', 'gamma', 'drag', 'initial_gap_m', 'initial_speed_mps', 'outside'}
#: The follower section: the paper's law's gains, terms and options.
_FOLLOWER_SETTINGS = (FollowerGains, ControlTerms, FollowerOptions)
_FOLLOWER_KEYS = {f.name for cls in _FOLLOWER_SETTINGS for f in settings(cls)}
#: The leader section's keys besides the profile's own (PROFILE_FIELDS); ``profile`` is
#: LeaderProfile.kind.
LEADER_COMMON = {'profile', 'gear_ratio', 'wheel_radius_m'}


class _Fields:
    """Typed reads from a raw mapping, raising ScenarioError with the dotted field name."""

    def __init__(self, source):
        self.source = source

    def fail(self, field, message):
        raise ScenarioError(self.source, field, message)

    def mapping(self, raw, field, allowed, required=()):
        if not isinstance(raw, dict):
            self.fail(field, f'expected a mapping, got {type(raw).__name__}')
        for name in raw:
            if name not in allowed:
                self.fail(f'{field}.{name}' if field else str(name),
                          f'unknown key; expected one of {sorted(allowed)}')
        for name in required:
            if name not in raw:
                self.fail(f'{field}.{name}' if field else name, 'missing (required)')
        return raw

    def number(self, raw, field, minimum=None, above=None, maximum=None, integer=False):
        kind = 'an integer' if integer else 'a number'
        if isinstance(raw, bool) or not isinstance(raw,
                                                   (int, float)) or (integer
                                                                     and not isinstance(raw, int)):
            self.fail(field, f'expected {kind}, got {raw!r}')
        if not math.isfinite(raw):
            self.fail(field, f'expected a finite number, got {raw!r}')
        if minimum is not None and maximum is not None and not minimum <= raw <= maximum:
            self.fail(field, f'expected {kind} in [{minimum:g}, {maximum:g}], got {raw!r}')
        if minimum is not None and raw < minimum:
            self.fail(field, f'expected {kind} >= {minimum}, got {raw!r}')
        if above is not None and raw <= above:
            self.fail(field, f'expected {kind} > {above}, got {raw!r}')
        if maximum is not None and raw > maximum:
            self.fail(field, f'expected {kind} <= {maximum}, got {raw!r}')
        return int(raw) if integer else float(raw)

    def boolean(self, raw, field):
        if not isinstance(raw, bool):
            self.fail(field, f'expected true or false, got {raw!r}')
        return raw

    def text(self, raw, field):
        if not isinstance(raw, str):
            self.fail(field, f'expected a string, got {raw!r}')
        return raw

    def choice(self, raw, field, choices):
        if raw not in choices:
            self.fail(field, f'expected one of {list(choices)}, got {raw!r}')
        return raw

    def setting(self, raw, field, spec):
        """
        Return a value of dataclass field ``spec`` (platoon_ros.core.fields).

        Checked by the type of its default, its range, its choices.
        """
        default = spec.default
        if spec.metadata.get('windows'):
            return _windows(self, raw, field, allow_empty=True)
        if 'choices' in spec.metadata:
            return self.choice(raw, field, spec.metadata['choices'])
        if isinstance(default, bool):
            return self.boolean(raw, field)
        if isinstance(default, str):
            return self.text(raw, field)
        return self.number(raw, field, integer=isinstance(default, int), **bounds(spec))

    def settings(self, cls, raw, section, skip=()):
        """
        Return the values of ``cls``'s settings given in mapping ``raw``, checked.

        The values of ``cls``'s settings given in mapping ``raw`` (section ``section``, '' for
        none), checked, by field name.
        """
        return {
            spec.name: self.setting(raw[key(spec)],
                                    f'{section}.{key(spec)}' if section else key(spec), spec)
            for spec in settings(cls) if key(spec) in raw and spec.name not in skip
        }

    def per_vehicle(self, raw, field, count, **bounds):
        """Return a number for every entry, or a list of ``count`` numbers."""
        if isinstance(raw, list):
            if len(raw) != count:
                self.fail(field,
                          f'expected {count} values (or one number for all), got {len(raw)}')
            return np.array([self.number(x, f'{field}[{i}]', **bounds) for i, x in enumerate(raw)])
        return np.full(count, self.number(raw, field, **bounds))


def _merge(base, override):
    """Deep merge of two raw scenario mappings: mappings merge, other values are replaced."""
    merged = dict(base)
    for name, value in override.items():
        if isinstance(value, dict) and isinstance(merged.get(name), dict):
            merged[name] = _merge(merged[name], value)
        else:
            merged[name] = value
    return merged


def read_raw(path, library=(), _seen=()):
    """
    Read a scenario file and resolve ``extends``.

    The name given to ``extends`` is looked up as ``<name>.yaml`` next to the file first, then in
    each directory of ``library`` in order (the package's scenarios: a user's file outside
    config/scenarios can extend a shipped one).

    :param library: directories searched after the file's own for the scenario it extends.
    :raises ScenarioError: for a missing or invalid file, a cycle, or an ``extends`` name found
        in none of those places (naming each).
    """
    path = Path(path)
    source = path.name
    if path.resolve() in _seen:
        raise ScenarioError(source, 'extends', f'cycle through {[p.name for p in _seen]}')
    try:
        raw = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ScenarioError(source, '(file)', f'no such scenario file: {path}') from None
    except yaml.YAMLError as err:
        raise ScenarioError(source, '(file)', f'not valid YAML: {_one_line(err)}') from None
    if not isinstance(raw, dict):
        raise ScenarioError(source, '(file)',
                            f'expected a mapping at the top level, got {type(raw).__name__}')
    base_name = raw.get('extends')
    if base_name is None:
        return raw
    if not isinstance(base_name, str) or not base_name or '/' in base_name:
        raise ScenarioError(source, 'extends', f'expected a scenario name, got {base_name!r}')
    places = (path.parent, *library)
    candidates = list(dict.fromkeys(Path(d) / f'{base_name}.yaml' for d in places))
    found = next((c for c in candidates if c.is_file()), None)
    if found is None:
        raise ScenarioError(source, 'extends', f'no scenario {base_name!r}: looked for '
                            f'{" and ".join(str(c) for c in candidates)}')
    base = read_raw(found, library, _seen + (path.resolve(),))
    base.pop('extends', None)
    override = {k: v for k, v in raw.items() if k != 'extends'}
    return _merge(base, override)


def load_scenario(path, library=()):
    """
    Load and validate a scenario file (``library``: as for :func:`read_raw`).

    :raises ScenarioError: naming the file and the field.
    """
    path = Path(path)
    return scenario_from_dict(read_raw(path, library), source=path.name)


def scenario_from_dict(raw, source='<scenario>'):
    """Validate a raw scenario mapping (``extends`` already resolved) into a :class:`Scenario`."""
    f = _Fields(source)
    f.mapping(
        raw, '', _TOP_KEYS - {'extends'},
        required=('name', 'duration_s', 'control_period_s', 'vehicles', 'follower', 'leader'))
    name = f.text(raw['name'], 'name')
    description = f.text(raw.get('description', ''), 'description')
    substeps_spec, lag_spec, seed_spec = settings(PlantSettings)
    seed = f.setting(raw.get('seed', seed_spec.default), 'seed', seed_spec)
    duration_s = f.number(raw['duration_s'], 'duration_s', above=0.0)
    # The scenario's timing keys are Timing's, but for the mode and the pace, which are the run's
    # (platoon run --mode, --pace).
    timing = _dataclass(f, Timing, {k: raw[k] for k in _TIMING_KEYS if k in raw}, '')
    period_s, theta_s, history, delay_periods = (timing.control_period_s, timing.theta_s,
                                                 timing.history, timing.delay_periods)
    problem = duration_problem(duration_s, period_s)
    if problem is not None:
        f.fail('duration_s', problem)
    substeps = f.setting(raw.get('integration_substeps', substeps_spec.default),
                         'integration_substeps', substeps_spec)

    veh = f.mapping(raw['vehicles'], 'vehicles', _VEHICLE_KEYS,
                    required=('count', 'gamma', 'drag', 'initial_gap_m', 'initial_speed_mps'))
    count = f.number(veh['count'], 'vehicles.count', minimum=2, integer=True)
    gamma = f.per_vehicle(veh['gamma'], 'vehicles.gamma', count, minimum=0.0)
    drag = f.per_vehicle(veh['drag'], 'vehicles.drag', count, minimum=0.0)
    speeds = f.per_vehicle(veh['initial_speed_mps'], 'vehicles.initial_speed_mps', count,
                           minimum=0.0)

    fol = f.mapping(raw['follower'], 'follower', _FOLLOWER_KEYS, required=('beta',))
    beta_spec, = (spec for spec in settings(FollowerGains) if spec.name == 'beta')
    beta = f.per_vehicle(fol['beta'], 'follower.beta', count - 1, **bounds(beta_spec))
    gains = FollowerGains(beta=beta, **f.settings(FollowerGains, fol, 'follower', skip=('beta',)))
    terms = ControlTerms(**f.settings(ControlTerms, fol, 'follower'))
    options = FollowerOptions(**f.settings(FollowerOptions, fol, 'follower'))
    sensors = _dataclass(f, SensorNoise, raw.get('sensors', {}), 'sensors')
    if 'detector_speed_std_mps' not in fol:
        options = replace(options, detector_speed_std_mps=detector_speed_std(sensors))
    sigma, potential_c, v_max = gains.sigma, gains.potential_c, options.v_max_mps
    allow_low_beta = options.allow_beta_below_alpha
    alphas = lipschitz_constant(drag, v_max)
    if not allow_low_beta:
        for k in range(1, count):
            if beta[k - 1] <= alphas[k - 1]:
                f.fail(
                    'follower.beta' if np.ndim(fol['beta']) == 0 else f'follower.beta[{k - 1}]',
                    f'vehicle {k} has beta = {beta[k - 1]:g} <= alpha_{k - 1} = '
                    f'2*drag_{k - 1}*v_max = '
                    f'{alphas[k - 1]:.4g}; Theorem 1 needs beta_k > alpha_(k-1). Set '
                    f'follower.allow_beta_below_alpha: true to run it anyway')

    controller = _controller(f, raw.get('controller', {}))
    compensated = theta_s > 0.0 and terms.delay_compensation and controller.law == 'paper'
    raw_gap = veh['initial_gap_m']
    if raw_gap == 'equilibrium' and controller.law != 'paper':
        gaps = desired_gap(controller, speeds[1:], 0.0)
        if np.any(gaps <= 0.0):
            f.fail(
                'vehicles.initial_gap_m',
                f"equilibrium: the {controller.law} law's desired gap at the initial "
                f'speed is not positive ({gaps.min():g} m)')
    elif raw_gap == 'equilibrium':
        delta = equilibrium_gap(potential_c, sigma)
        headway = theta_s * speeds[1:] if (compensated and history == 'moving') else 0.0
        gaps = np.full(count - 1, delta) + headway
    else:
        gaps = f.per_vehicle(raw_gap, 'vehicles.initial_gap_m', count - 1, above=0.0)
    if compensated:
        regulated = initial_regulated_gap(gaps, speeds[1:], theta_s, history)
        for k in np.flatnonzero(regulated <= 0.0):
            f.fail(
                'vehicles.initial_gap_m',
                f'vehicle {k + 1}: the initial regulated gap y_{k}(-theta) - y_{k + 1}(0) = '
                f'{regulated[k]:.6g} m is not positive under history {history!r} (theta = '
                f'{theta_s} s, '
                f'speed {speeds[k + 1]} m/s); the potential is singular there')

    limits = _dataclass(f, ActuatorLimits, raw.get('limits', {}), 'limits')
    plant = f.mapping(raw.get('plant', {}), 'plant', {key(lag_spec)})
    actuation_lag_s = f.setting(plant.get(key(lag_spec), lag_spec.default),
                                'plant.actuation_lag_s', lag_spec)

    lnk = f.mapping(raw.get('links', {}), 'links', {key(spec) for spec in settings(LinkConfig)})
    links = _dataclass(f, LinkConfig, {'delay_s': theta_s, **lnk}, 'links')

    outside = _outside(f, veh.get('outside', []), count)
    events = _events(f, raw.get('events', []), count, outside, duration_s, period_s,
                     controller.law)
    _check_lane(f, events, outside, count, gaps, speeds, beta, alphas, allow_low_beta, theta_s,
                compensated)
    attacks = _attacks(f, raw.get('attacks', []), count, controller.law)

    return Scenario(
        name=name,
        description=description,
        seed=seed,
        duration_s=duration_s,
        control_period_s=period_s,
        theta_s=theta_s,
        delay_periods=delay_periods,
        history=history,
        integration_substeps=substeps,
        model=VehicleModel(gamma, drag),
        initial_gaps_m=gaps,
        initial_speeds_mps=speeds,
        limits=limits,
        gains=gains,
        terms=terms,
        options=options,
        leader=_leader(f, raw['leader']),
        sensors=sensors,
        links=links,
        controller=controller,
        actuation_lag_s=actuation_lag_s,
        manoeuvres=_manoeuvres(f, raw.get('manoeuvres', {})),
        outside=outside,
        events=events,
        attacks=attacks,
    )


def _attacks(f, raw, count, law):
    """Return the scenario's :class:`~platoon_ros.core.attack.Attack` s, each checked."""
    if not isinstance(raw, list):
        f.fail('attacks', f'expected a list of attack mappings, got {raw!r}')
    if raw and law != 'paper':
        f.fail('attacks', "expected no attacks: they forge u_(k-1), which only the paper's law "
               f'uses, and controller.law is {law!r}')
    attacks = []
    for i, item in enumerate(raw):
        attack = _dataclass(f, Attack, item, f'attacks[{i}]')
        if attack.link >= count:
            f.fail(f'attacks[{i}].link', f'expected a follower in [1, {count - 1}], got '
                   f'{attack.link}')
        attacks.append(attack)
    return tuple(attacks)


def _one_line(err):
    """
    Return a YAML error as one line.

    What is wrong and where (line and column, counted from 1).
    """
    mark = getattr(err, 'problem_mark', None)
    where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark is not None else ''
    return f'{getattr(err, "problem", None) or err}{where}'


def _outside(f, raw, count):
    """``vehicles.outside``: distinct follower indices (the leader drives the lane)."""
    if not isinstance(raw, list):
        f.fail('vehicles.outside', f'expected a list of vehicle indices, got {raw!r}')
    outside = []
    for i, k in enumerate(raw):
        k = f.number(k, f'vehicles.outside[{i}]', minimum=1, maximum=count - 1, integer=True)
        if k in outside:
            f.fail(f'vehicles.outside[{i}]', f'vehicle {k} is listed twice')
        outside.append(k)
    return tuple(sorted(outside))


def _events(f, raw, count, outside, duration_s, period_s, law):
    """``events``: lane events in time order, each at a whole period inside the run."""
    if not isinstance(raw, list):
        f.fail('events', f'expected a list of events, got {raw!r}')
    if raw and law != 'paper':
        f.fail(
            'events',
            f"lane events are implemented for the paper's law only, got controller.law {law!r}")
    events = []
    for i, item in enumerate(raw):
        field = f'events[{i}]'
        if not isinstance(item, dict):
            f.fail(field,
                   f'expected a mapping {{at_s, leave}} or {{at_s, merge, behind}}, got {item!r}')
        kind = LEAVE if 'leave' in item else MERGE if 'merge' in item else None
        if kind is None:
            f.fail(field, 'expected a leave or a merge key')
        f.mapping(item, field, {'at_s', 'leave'} if kind == LEAVE else {'at_s', 'merge', 'behind'},
                  required=('at_s',) if kind == LEAVE else ('at_s', 'behind'))
        at_s = f.number(item['at_s'], f'{field}.at_s', above=0.0)
        if at_s >= duration_s:
            f.fail(
                f'{field}.at_s',
                f'expected a time inside the run (< duration_s = {duration_s:g} s), got {at_s:g}')
        period = int(round(at_s / period_s))
        if abs(period * period_s - at_s) > 1e-9:
            f.fail(f'{field}.at_s',
                   f'expected a whole number of control periods ({period_s} s), got {at_s:g}')
        if events and period < events[-1].period:
            f.fail(f'{field}.at_s',
                   f'events must come in time order; the one before is at {events[-1].at_s:g} s')
        vehicle = f.number(item[kind], f'{field}.{kind}', minimum=0, maximum=count - 1,
                           integer=True)
        if vehicle == 0:
            f.fail(f'{field}.{kind}', 'the leader (vehicle 0) cannot leave or merge')
        behind = -1
        if kind == MERGE:
            behind = f.number(item['behind'], f'{field}.behind', minimum=0, maximum=count - 1,
                              integer=True)
        events.append(LaneEvent(at_s, period, kind, vehicle, behind))
    return tuple(events)


def _check_lane(f, events, outside, count, gaps, speeds, beta, alphas, allow_low_beta, theta_s,
                compensated):
    """
    Replay the lane order through the events.

    Who leaves is in the lane, who merges is outside and merges behind a lane vehicle with a
    follower, into a gap whose halves keep a positive regulated gap at the initial speeds; each new
    predecessor pair meets beta_k > alpha_(k-1).
    """
    lane = Lane(count, outside)
    y = scenario_positions(gaps, outside, count)
    for i, event in enumerate(events):
        field = f'events[{i}]'
        k = event.vehicle
        if event.kind == LEAVE:
            if k not in lane.order:
                f.fail(f'{field}.leave', f'vehicle {k} is not in the lane at {event.at_s:g} s')
        else:
            if k in lane.order:
                f.fail(
                    f'{field}.merge',
                    f'vehicle {k} is already in the lane at {event.at_s:g} s (list it in '
                    f'vehicles.outside, or let it leave first)')
            j = event.behind
            if j == k or j not in lane.order:
                f.fail(f'{field}.behind', f'vehicle {j} is not in the lane at {event.at_s:g} s')
            follower = lane.follower_of(j)
            if follower is None:
                f.fail(
                    f'{field}.behind',
                    f'vehicle {j} has no follower at {event.at_s:g} s: a merge needs a gap '
                    f'between two vehicles')
            half = 0.5 * (y[j] - y[follower])
            regulated = half - theta_s * speeds[follower] if compensated else half
            if regulated <= 0.0:
                f.fail(
                    f'{field}.behind',
                    f'the gap behind vehicle {j} (initially {2 * half:.6g} m) is too small: '
                    f'each half leaves a regulated gap of {regulated:.6g} m at the initial '
                    "speed, at or below the potential's singularity")
            y[k] = y[follower] + half
        changed = lane.apply(event)
        pred = lane.predecessors()
        for v in (changed, k if event.kind == MERGE else None):
            if v is None or allow_low_beta:
                continue
            if beta[v - 1] <= alphas[pred[v - 1]]:
                f.fail(
                    f'{field}',
                    f'vehicle {v} then follows vehicle {pred[v - 1]} with beta = {beta[v - 1]:g} '
                    '<= '
                    f'alpha_{pred[v - 1]} = {alphas[pred[v - 1]]:.4g}; Theorem 1 needs beta_k > '
                    f'alpha of the predecessor')


def scenario_positions(gaps, outside, count):
    """Positions at t = 0 (m) from the gaps (see :meth:`Scenario.initial_positions_m`)."""
    y = np.zeros(count)
    last = 0.0
    for k in range(1, count):
        y[k] = last - gaps[k - 1]
        if k not in outside:
            last = y[k]
    return y


def _manoeuvres(f, raw):
    if not isinstance(raw, dict):
        f.fail('manoeuvres',
               f'expected a mapping of name -> leader mapping, got {type(raw).__name__}')
    return {str(name): _leader(f, profile, f'manoeuvres.{name}') for name, profile in raw.items()}


def _controller(f, raw):
    f.mapping(raw, 'controller', {'law'} | set(GAIN_SECTIONS))
    law = f.choice(raw.get('law', 'paper'), 'controller.law', LAWS)
    gains = {
        name: _dataclass(f, cls, raw.get(name, {}), f'controller.{name}')
        for name, cls in GAIN_SECTIONS.items()
    }
    return ControllerConfig(law=law, **gains)


def dataclass_from_dict(cls, raw, source='<settings>', section=''):
    """
    Validate a raw mapping of the settings of dataclass ``cls`` into a ``cls``.

    Validate a raw mapping of the settings of dataclass ``cls`` (platoon_ros.core.fields: each
    checked by its type, range and choices, then by ``cls`` itself) into a ``cls``; the fields not
    given take their defaults. Raises :class:`ScenarioError` naming ``<section>.<field>``.
    """
    return _dataclass(_Fields(source), cls, raw, section)


def _dataclass(f, cls, raw, section):
    f.mapping(raw, section, {key(spec) for spec in settings(cls)})
    values = f.settings(cls, raw, section)
    try:
        return cls(**values)
    except ValueError as err:  # the dataclass's own checks name the field first
        name, _, message = str(err).partition(': ')
        f.fail(f'{section}.{name}' if section else name, message)


def controller_from_dict(raw, source='<controller>'):
    """
    Validate a raw ``controller`` mapping into a ControllerConfig.

    Validate a raw ``controller`` mapping (the scenario's schema: ``law`` and the ``acc``,
    ``ploeg``, ``path`` gains) into a :class:`~platoon_ros.core.baselines.ControllerConfig`.
    """
    return _controller(_Fields(source), raw)


def leader_from_dict(raw, source='<leader>', select=False):
    """
    Validate a raw ``leader`` mapping (the scenario's schema) into a :class:`LeaderProfile`.

    ``select``: ``raw`` holds every field (a node's parameters), of which only the profile's are
    used.
    """
    if select and isinstance(raw, dict) and raw.get('profile') in PROFILE_FIELDS:
        raw = {name: raw[name] for name in LEADER_COMMON | set(PROFILE_FIELDS[raw['profile']])}
    return _leader(_Fields(source), raw)


def _leader(f, raw, field='leader'):
    if not isinstance(raw, dict):
        f.fail(field, f'expected a mapping, got {type(raw).__name__}')
    kind = f.choice(raw.get('profile'), f'{field}.profile', PROFILES)
    own = set(PROFILE_FIELDS[kind])
    f.mapping(raw, field, LEADER_COMMON | own, required=tuple(sorted(own - {'ramp_s'})))
    values = f.settings(LeaderProfile, raw, field, skip=('kind',))
    if kind == 'pulses' and not values['pulses_s']:
        f.fail(f'{field}.pulses_s',
               f'expected a list of [start_s, end_s] pairs, got {raw["pulses_s"]!r}')
    return LeaderProfile(kind=kind, **values)


def _windows(f, raw, field, allow_empty=False):
    """
    Return a list of ``[start_s, end_s]`` pairs with 0 <= start < end.

    A list of ``[start_s, end_s]`` pairs with 0 <= start < end (leader pulses, link outages).
    """
    if not isinstance(raw, list) or not (raw or allow_empty):
        f.fail(field, f'expected a list of [start_s, end_s] pairs, got {raw!r}')
    windows = []
    for i, pair in enumerate(raw):
        if not isinstance(pair, list) or len(pair) != 2:
            f.fail(f'{field}[{i}]', f'expected [start_s, end_s], got {pair!r}')
        start = f.number(pair[0], f'{field}[{i}][0]', minimum=0.0)
        end = f.number(pair[1], f'{field}[{i}][1]', above=start)
        windows.append((start, end))
    return tuple(windows)
