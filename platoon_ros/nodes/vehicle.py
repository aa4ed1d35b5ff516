"""vehicle: one vehicle of the platoon, the leader (index 0) or a follower (index k >= 1).

A follower computes its control once per control period with the law of its ``controller``
parameter and publishes it on ``control`` stamped with the sample time: ``paper`` (default),
``u_k = u_{k-1}(t - theta) + u_k^l`` (platoon_ros.core.follower), or a comparison law of
platoon_ros.core.baselines (``acc``, ``ploeg``, ``path``, gains ``acc.*``, ``ploeg.*``, ``path.*``).
Its inputs are its own readings (``gap``, ``gap_rate``, ``speed``) and what its law needs over the
radio, each link through a delay relay: the predecessor's control (``predecessor_control``; not
acc) and, for path, the leader's control and speed (``leader_control``, ``leader_speed``) of the
same period. It learns its predecessor's model ``f_{k-1}`` from the predecessor's latched ``model``
topic (path also the leader's, as ``leader_model``) and publishes its own. The leader runs the
leader profile on its ``speed`` samples.

Periods are computed in order. In lockstep a follower waits for each link's sample of period
``n - theta/period`` until it has it or that relay's watermark for t_n says it will not come in
time (the plant waits for every control and the relays' releases follow the ticks, so this is
deterministic). In realtime it waits for them at most ``realtime_wait_s`` after its own readings
are in (or until the next period's readings are). Without the predecessor's control the paper's
law holds the last one for up to ``hold_limit_s``, then drives autonomously
(platoon_ros.core.follower); the mode, when it began and why are on /diagnostics, published at once
when the mode changes, and in the log. A comparison law holds a missing sample at the newest one
received. Every link's samples go through the checks of platoon_ros.core.inputs.LinkSamples.
"""
import functools
import math
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

from platoon_ros.core.baselines import LAWS, BaselineFollower
from platoon_ros.core.controller import ControlTerms, FollowerGains
from platoon_ros.core.follower import COOPERATIVE, FALLBACK_MARGIN_M, HOLD_LIMIT_S, Follower
from platoon_ros.core.inputs import REJECTIONS, PeriodInputs, period_of
from platoon_ros.core.lane import next_in_lane, predecessor_at, schedule_from_flat
from platoon_ros.core.leader import PROFILES
from platoon_ros.core.measurements import HISTORY_CONVENTIONS
from platoon_ros.core.scenario import GAIN_FIELDS, ScenarioError, controller_from_dict, leader_from_dict
from platoon_ros.core.vehicle_model import VehicleModel, lipschitz_constant
from platoon_ros.nodes import _cdr
from platoon_ros.nodes import interfaces as ifc
from platoon_ros.nodes.membership import RunMembership
from platoon_ros.nodes.parameters import ParameterError, declare
from platoon_ros.nodes.spin import parse_node_args, request_shutdown, run_nodes

# Leader profile fields with their defaults: the paper's pulses (config/scenarios/paper_baseline.yaml).
LEADER_FIELDS = {'torque_nm': 15.0, 'low_nm': 15.0, 'high_nm': 30.0, 'ramp_s': 2.0, 'brake_at_s': 10.0,
                 'brake_torque_nm': -30.0, 'amplitude_nm': 5.0, 'frequency_hz': 0.1}
# Realtime: a node that learns the start time this long after it joins the running platoon (s).
JOIN_AFTER_S = 0.5
# A lockstep follower that waits longer than this for its predecessor's control says so (s, wall).
STALL_WARNING_S = 5.0
# The comparison laws' gain parameters (<law>.<field>; bounds from the scenario schema, GAIN_FIELDS).
GAIN_DESCRIPTIONS = {
    'acc.headway_s': 'ACC time headway h (s)', 'acc.lambda_per_s': 'ACC gain lambda (1/s)',
    'acc.standstill_m': 'ACC standstill distance r (m)', 'ploeg.headway_s': "Ploeg's time headway h (s)",
    'ploeg.kp': "Ploeg's gain kp (1/s^2)", 'ploeg.kd': "Ploeg's gain kd (1/s)",
    'ploeg.standstill_m': "Ploeg's standstill distance r (m)", 'path.c1': 'PATH weight C1 of the leader (-)',
    'path.xi': 'PATH damping ratio xi (>= 1)', 'path.omega_n': 'PATH bandwidth omega_n (rad/s)',
    'path.spacing_m': 'PATH constant spacing (m)'}
# Largest value of a gain parameter's descriptor range where the schema sets none.
GAIN_MAX = 1e6
# The topic and message type of each link a law may need (its relay's output).
LINK_TOPICS = {'predecessor': ifc.PREDECESSOR_CONTROL, 'leader_control': ifc.LEADER_CONTROL,
               'leader_speed': ifc.LEADER_SPEED}


class VehicleNode(Node):
    """One vehicle: parameters, the core law, and the topics of platoon_ros.nodes.interfaces."""

    def __init__(self, **node_options):
        super().__init__('vehicle', **node_options)
        self._read_parameters()
        self.membership = RunMembership(self)
        self.inputs = PeriodInputs(self.period_ns, ('speed',) if self.is_leader else ('gap', 'rate', 'speed'))
        self._early_samples = []  # (link, stamp ns, value) received before t0 was known
        self.start_time_conflicts = 0
        self.non_finite_controls = 0
        self._watermark_ns = dict.fromkeys(self.links, -1)  # lockstep: each relay's newest watermark (ns)
        self._waiting_for = ()
        self._next_diagnostics_ns = 0
        self._waiting_since = None
        self._deadline_timer = None
        self.exit_code = 0
        self._control_pub = self.create_publisher(AccelStamped, ifc.CONTROL, ifc.PERIODIC_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, ifc.DIAGNOSTICS, ifc.DIAGNOSTICS_QOS)
        model_pub = self.create_publisher(Float64MultiArray, ifc.MODEL, ifc.LATCHED_QOS)
        model_pub.publish(Float64MultiArray(
            layout=_model_layout(), data=[float(self.model.gamma), float(self.model.drag)]))
        self._model_pub = model_pub
        self.create_subscription(ifc.MESSAGE_TYPES[ifc.START_TIME], ifc.START_TIME, self._on_start_time,
                                 ifc.LATCHED_QOS)
        # Per-period topics are read raw: the few fields needed, straight from the bytes (nodes/_cdr.py).
        self.create_subscription(ifc.MESSAGE_TYPES[ifc.SPEED], ifc.SPEED, self._on_speed, ifc.PERIODIC_QOS, raw=True)
        if self.is_leader:
            self.membership.announce_ready()
            return
        self.create_subscription(ifc.MESSAGE_TYPES[ifc.GAP], ifc.GAP, self._on_gap, ifc.PERIODIC_QOS, raw=True)
        self.create_subscription(ifc.MESSAGE_TYPES[ifc.GAP_RATE], ifc.GAP_RATE, self._on_gap_rate, ifc.PERIODIC_QOS,
                                 raw=True)
        for link in self.links:
            topic = LINK_TOPICS[link]
            self.create_subscription(ifc.MESSAGE_TYPES[topic], topic, functools.partial(self._on_link_sample, link),
                                     ifc.PERIODIC_QOS, raw=True)
        if self.schedule is None:
            self.create_subscription(Float64MultiArray, ifc.PREDECESSOR_MODEL, self._on_predecessor_model,
                                     ifc.LATCHED_QOS)
        else:
            self._scheduled_models = {}
            self._scheduled_source = None
            for source in sorted({source for _, source in self.schedule if source >= 0}):
                self.create_subscription(Float64MultiArray, f'{ifc.vehicle_namespace(source)}/{ifc.MODEL}',
                                         functools.partial(self._on_scheduled_model, source), ifc.LATCHED_QOS)
            if self.schedule[0][1] < 0:  # outside the lane at the start: no readings before it merges
                start = next_in_lane(self.schedule, 0)
                self.inputs.skip_to(2**62 if start is None else start)
        if self.law == 'path':
            self.create_subscription(Float64MultiArray, ifc.LEADER_MODEL, self._on_leader_model, ifc.LATCHED_QOS)
        if self.mode == 'lockstep':
            self.create_timer(1.0, self._check_stall, clock=rclpy.clock.Clock())
        self._announce_if_ready()

    # --- parameters -------------------------------------------------------------------------------
    def _read_parameters(self):
        name = self.get_name()
        self.index = declare(self, 'index', 1, 'position in the string, 0 = leader', 0, 100_000)
        self.mode = declare(self, 'mode', 'lockstep', 'time mode of the graph', choices=ifc.MODES)
        period_s = declare(self, 'control_period_s', 0.01, 'control period (s)', 1e-6, 1.0)
        theta_s = declare(self, 'theta_s', 0.0, 'communication delay the law compensates (s)', 0.0, 60.0)
        gamma = declare(self, 'gamma', 0.011, 'own rolling-resistance coefficient (-)', 0.0, 10.0)
        drag = declare(self, 'drag', 0.463, 'own air-drag constant (1/m)', 0.0, 100.0)
        self.realtime_wait_s = declare(self, 'realtime_wait_s', 0.5 * period_s,
                                       "realtime: longest wait for the predecessor's control after the own "
                                       'readings are in (s)', 0.0, 60.0)
        self.diagnostics_period_s = declare(self, 'diagnostics_period_s', 1.0,
                                            'period of the /diagnostics status, on the stamps\' clock (s)', 1e-3, 3600.0)
        self.fail_safe_control_mps2 = declare(self, 'fail_safe_control_mps2', -5.0,
                                              'control published for a period whose law gives a non-finite value '
                                              '(m/s^2, a braking command)', -1e3, 0.0)
        self.model = VehicleModel(gamma, drag)
        self.period_s = period_s
        self.period_ns = ifc.seconds_to_ns(period_s)
        self.delay_periods = int(round(theta_s / period_s))
        if abs(self.delay_periods * period_s - theta_s) > 1e-9:
            raise ParameterError(name, 'theta_s', f'expected a whole number of control periods '
                                                  f'({period_s} s), got {theta_s}')
        self.is_leader = self.index == 0
        self.frame_id = f'vehicle_{self.index}'
        self.law, self.links = None, ()
        if self.is_leader:
            self.leader = self._read_leader()
            return
        gains = FollowerGains(
            beta=declare(self, 'beta', 100.0, 'relative-speed gain beta_k (1/s)', 1e-9, 1e6),
            sigma=declare(self, 'sigma', 1.0, 'constant of the sigma-norm (> 0)', 1e-9, 1e6),
            potential_c=declare(self, 'potential_c', 100.0, 'constant c of the potential (> 0)', 1e-9, 1e9))
        terms = ControlTerms(
            feedforward=declare(self, 'feedforward', True, "add the predecessor's control u_{k-1}(t - theta)"),
            heterogeneity_compensation=declare(self, 'heterogeneity_compensation', True,
                                               'add -f_k(v_k) + f_{k-1}(v_k)'),
            delay_compensation=declare(self, 'delay_compensation', True,
                                       'regulate the theta-shifted measurements of Section V'),
            printed_potential_sign=declare(self, 'printed_potential_sign', False,
                                           'use + grad V as printed in eq. (ours-del): wrong, for the ablation'))
        self.v_max_mps = declare(self, 'v_max_mps', 60.0, 'speed bound of the Lipschitz-like condition (m/s)', 1e-9, 1e4)
        self.allow_beta_below_alpha = declare(self, 'allow_beta_below_alpha', False,
                                              'run even if beta <= alpha_{k-1} (Theorem 1 does not hold)')
        history = declare(self, 'history', 'frozen', 'convention for t in (-theta, 0]', choices=HISTORY_CONVENTIONS)
        flat = declare(self, 'predecessor_schedule', Parameter.Type.INTEGER_ARRAY, 'lane events (lockstep): the '
                       'predecessors over the run, [0, vehicle, from_period, vehicle, ...], vehicle -1 outside the '
                       'lane; unset: predecessor_model') or []
        try:
            self.schedule = schedule_from_flat(flat) or None
        except ValueError as error:
            raise ParameterError(name, 'predecessor_schedule', str(error)) from None
        if self.schedule is not None and self.mode != 'lockstep':
            raise ParameterError(name, 'predecessor_schedule', f'expected lockstep mode (the schedule is in periods '
                                 f'of sim time), got mode {self.mode}')
        hold_limit_s = declare(self, 'hold_limit_s', HOLD_LIMIT_S, 'oldest a held predecessor control may be, '
                               'relative to the one needed, before the autonomous law takes over (s)', 0.0, 3600.0)
        fallback_margin_m = declare(self, 'fallback_margin_m', FALLBACK_MARGIN_M, 'how much larger the gap the '
                                    'autonomous law keeps is than the cooperative equilibrium (m)', 0.0, 1e4)
        config = self._read_controller()
        self.law = config.law
        self.links = BaselineFollower.LINKS.get(self.law, ('predecessor',))
        if self.law == 'paper':
            self.follower = Follower(self.model, gains, terms, self.delay_periods, period_s, history, hold_limit_s,
                                     fallback_margin_m)
        else:
            leader_speed0 = declare(self, 'leader_initial_speed_mps', 10.0, "path: the leader's speed at t = 0, "
                                    "the leader links' history before t = theta (m/s)", 0.0, 1e4)
            self.follower = BaselineFollower(config, self.model, self.delay_periods, period_s, history,
                                             leader_speed0_mps=leader_speed0)

    def _read_controller(self):
        """The ``controller`` law and every comparison law's gains, validated as the scenario's
        ``controller`` section is (platoon_ros.core.scenario.controller_from_dict)."""
        raw = {'law': declare(self, 'controller', 'paper', "control law: the paper's, or a comparison law "
                              '(platoon_ros.core.baselines)', choices=LAWS)}
        for section, (cls, bounds) in GAIN_FIELDS.items():
            defaults = cls()
            raw[section] = {}
            for key, bound in bounds.items():
                name = f'{section}.{key}'
                low = bound.get('minimum', bound.get('above'))
                raw[section][key] = declare(self, name, float(getattr(defaults, key)), GAIN_DESCRIPTIONS[name], low,
                                            bound.get('maximum', GAIN_MAX))
        try:
            return controller_from_dict(raw, source=self.get_name())
        except ScenarioError as err:
            parameter = err.field.removeprefix('controller.')
            raise ParameterError(self.get_name(), 'controller' if parameter == 'law' else parameter,
                                 err.message) from None

    def _read_leader(self):
        profile = declare(self, 'leader.profile', 'pulses', 'leader torque profile', choices=PROFILES)
        raw = {'profile': profile,
               'gear_ratio': declare(self, 'leader.gear_ratio', 1.8, 'gear ratio eta (-)', 1e-9, 1e3),
               'wheel_radius_m': declare(self, 'leader.wheel_radius_m', 0.5, 'wheel radius R (m)', 1e-9, 1e3)}
        values = {key: declare(self, f'leader.{key}', default, f'leader profile field {key} (units in its name)')
                  for key, default in LEADER_FIELDS.items()}
        pulses = declare(self, 'leader.pulses_s', [10.0, 20.0, 35.0, 45.0, 60.0, 70.0],
                         'pulse edges [start_0, end_0, start_1, ...] (s)')
        wanted = {'constant': ('torque_nm',), 'pulses': ('low_nm', 'high_nm', 'ramp_s'),
                  'brake': ('torque_nm', 'brake_at_s', 'brake_torque_nm', 'ramp_s'),
                  'sinusoid': ('torque_nm', 'amplitude_nm', 'frequency_hz')}[profile]
        raw.update({key: values[key] for key in wanted})
        if profile == 'pulses':
            if len(pulses) % 2:
                raise ParameterError(self.get_name(), 'leader.pulses_s', f'expected pairs of edges, got {pulses}')
            raw['pulses_s'] = [[pulses[i], pulses[i + 1]] for i in range(0, len(pulses), 2)]
        try:
            return leader_from_dict(raw, source=self.get_name())
        except ScenarioError as err:
            raise ParameterError(self.get_name(), f'leader.{err.field.split(".")[-1]}', str(err).split(': ', 2)[-1]) \
                from None

    # --- callbacks ----------------------------------------------------------------------------------
    def _on_start_time(self, msg):
        t0_ns = ifc.stamp_ns(msg.clock)
        if not self.inputs.start(t0_ns):
            self.start_time_conflicts += 1
            self.get_logger().error(f'ignoring a second start time {t0_ns} ns on {ifc.START_TIME}: the run started '
                                    f'at {self.inputs.t0_ns} ns (two plants on this ROS domain?)')
            return
        if self.mode == 'realtime':
            self._join_if_running(t0_ns)
        for link, stamp, value in self._early_samples:
            self._add_sample(link, stamp, value)
        self._early_samples = []
        self._advance()

    def _join_if_running(self, t0_ns):
        """Realtime: a node started (or restarted) after the run began starts at the current period,
        from the current measurements, instead of replaying the readings it was sent since t0."""
        current = (rclpy.clock.Clock().now().nanoseconds - t0_ns) // self.period_ns
        if current * self.period_s <= JOIN_AFTER_S:
            return
        self.inputs.skip_to(current)
        if not self.is_leader:
            self.follower.join_at(current)
        self.get_logger().warning(f'joining the running platoon at period {current} ({current * self.period_s:.2f} s '
                                  'after its start)')

    def _on_speed(self, data):
        self._offer(_cdr.stamp_ns(data), 'speed', _cdr.vector_x(data))

    def _on_gap(self, data):
        self._offer(_cdr.stamp_ns(data), 'gap', _cdr.range_value(data))

    def _on_gap_rate(self, data):
        self._offer(_cdr.stamp_ns(data), 'rate', _cdr.vector_x(data))

    def _on_link_sample(self, link, data):
        """A sample (or, in lockstep, a watermark) from the relay of ``link``."""
        stamp, value = _cdr.stamp_ns(data), _cdr.vector_x(data)
        if _cdr.frame_id(data) == ifc.WATERMARK_FRAME:
            self._watermark_ns[link] = max(self._watermark_ns[link], stamp)
            self._advance()
            return
        if self.inputs.t0_ns is None:
            self._early_samples.append((link, stamp, value))
            return
        self._add_sample(link, stamp, value)
        self._advance()

    def _add_sample(self, link, stamp, value):
        reason = self.follower.add_sample(link, period_of(stamp, self.inputs.t0_ns, self.period_ns), value)
        if reason is not None:
            self.get_logger().warning(f'rejected a {LINK_TOPICS[link]} sample stamped {stamp} ns ({reason})',
                                      throttle_duration_sec=1.0)

    def _model(self, msg, whose):
        """The VehicleModel of a ``model`` message, or None (logged) if it is not two finite values >= 0."""
        model = _model_of(msg)
        if model is None:
            self.get_logger().error(f'ignoring {whose} model {list(msg.data)}: expected [gamma, drag], finite and >= 0')
        return model

    def _on_predecessor_model(self, msg):
        model = self._model(msg, 'a predecessor')
        if model is None:
            return
        alpha = lipschitz_constant(model.drag, self.v_max_mps)
        if self.law == 'paper' and self.follower.gains.beta <= alpha and not self.allow_beta_below_alpha:
            self.get_logger().error(
                f'refusing to drive: beta = {self.follower.gains.beta:g} <= alpha_{self.index - 1} = 2*drag*v_max = '
                f'{alpha:.4g} of the predecessor; Theorem 1 needs beta_k > alpha_(k-1) '
                f'(set allow_beta_below_alpha to run anyway)')
            self.exit_code = 2
            request_shutdown(self.context)
            return
        self.follower.predecessor = model
        self._announce_if_ready()
        self._advance()

    def _on_scheduled_model(self, source, msg):
        model = self._model(msg, f'vehicle {source}\'s')
        if model is None:
            return
        self._scheduled_models[source] = model
        self._announce_if_ready()
        self._advance()

    def _follow_schedule(self, n):
        """With a predecessor schedule: follow the predecessor it gives for period n (retargeting the
        law when it changes); False while that predecessor's model is not in yet."""
        source = predecessor_at(self.schedule, n)
        if source == self._scheduled_source:
            return True
        model = self._scheduled_models.get(source)
        if model is None:
            return False
        if self._scheduled_source is None and n == 0:
            self.follower.predecessor = model
        else:
            self.follower.retarget(n, model, f'following vehicle {source} from period {n} (lane event)')
            self.get_logger().info(f'period {n}: following vehicle {source} (lane event)')
        self._scheduled_source = source
        return True

    def _on_leader_model(self, msg):
        model = self._model(msg, 'a leader')
        if model is None:
            return
        self.follower.leader = model
        self._announce_if_ready()
        self._advance()

    def _announce_if_ready(self):
        """Say that this follower is ready (platoon_ros.nodes.membership) once it knows every model
        its law needs: with a predecessor schedule, those of every scheduled predecessor."""
        if self.schedule is None:
            known = self._models_known()
        else:
            known = (set(self._scheduled_models) >= {source for _, source in self.schedule if source >= 0}
                     and (self.law != 'path' or self.follower.leader is not None))
        if known:
            self.membership.announce_ready()

    def _models_known(self):
        """Whether the models the law needs are in: the predecessor's (not acc), the leader's (path)."""
        follower = self.follower
        return ((self.law == 'acc' or follower.predecessor is not None)
                and (self.law != 'path' or follower.leader is not None))

    def _offer(self, stamp, key, value):
        """Offer one reading stamped ``stamp`` (ns) and compute what is complete."""
        reason = self.inputs.offer(stamp, key, value)
        if reason is not None:
            self.get_logger().warning(f'rejected a {key} reading stamped {stamp} ns ({reason})',
                                      throttle_duration_sec=1.0)
            return
        self._advance()

    # --- the law, period by period -----------------------------------------------------------------
    def _advance(self, give_up=False):
        """Compute every period whose inputs are in, in order. ``give_up``: the realtime wait for the
        predecessor's control of the next period is over."""
        inputs = self.inputs
        while inputs.complete(inputs.next_period):
            n = inputs.next_period
            if not self.is_leader:
                if self.schedule is not None and not self._follow_schedule(n):
                    return
                if not self._models_known():
                    return
                missing = self.follower.missing(n)
                if self.mode == 'lockstep':
                    # Each relay's watermark at t_n: what is not in by now will not come in time.
                    waiting = (tuple(link for link in missing if self._watermark_ns[link] < inputs.stamp_ns(n))
                               if missing else ())
                else:
                    waiting = () if give_up or inputs.complete(n + 1) else missing
                self._waiting_for = waiting
                if waiting:
                    if self._waiting_since is None:
                        self._waiting_since = time.monotonic()  # s, for the stall warning
                        if self.mode == 'realtime':
                            self._deadline_timer = self.create_timer(
                                self.realtime_wait_s, self._wait_is_over, clock=rclpy.clock.Clock())
                    return
                give_up = False
            self._waiting_since = None
            if self._deadline_timer is not None:
                self.destroy_timer(self._deadline_timer)
                self._deadline_timer = None
            readings = inputs.take(n)
            mode_changed = False
            if self.is_leader:
                u = self.leader.control(n * self.period_s)
            elif self.law != 'paper':
                u, _ = self.follower.control(n, readings['gap'], readings['rate'], readings['speed'])
            else:
                mode = self.follower.mode
                u = self.follower.control(n, readings['gap'], readings['rate'], readings['speed'])[0]
                mode_changed = self.follower.mode != mode
                if mode_changed:
                    self._log_mode(n)
            u = float(u)
            if not math.isfinite(u):
                self.non_finite_controls += 1
                self.get_logger().error(f'period {n}: the law gave {u} (readings {readings}); publishing the '
                                        f'fail-safe control {self.fail_safe_control_mps2} m/s^2',
                                        throttle_duration_sec=1.0)
                u = self.fail_safe_control_mps2
            stamp = inputs.stamp_ns(n)
            self._control_pub.publish(_cdr.stamped_vector(stamp, self.frame_id, u))
            if stamp >= self._next_diagnostics_ns or (not self.is_leader and mode_changed):
                self._publish_diagnostics(ifc.to_stamp(stamp), u)
                self._next_diagnostics_ns = stamp + ifc.seconds_to_ns(self.diagnostics_period_s)

    def _log_mode(self, n):
        # rclpy wants one severity per logging call site.
        text = f'period {n}: {self.follower.mode}: {self.follower.mode_reason}'
        if self.follower.mode == COOPERATIVE:
            self.get_logger().info(text, throttle_duration_sec=1.0)
        else:
            self.get_logger().warning(text, throttle_duration_sec=1.0)

    def _wait_is_over(self):
        if self._deadline_timer is None:
            return
        self.destroy_timer(self._deadline_timer)
        self._deadline_timer = None
        self._advance(give_up=True)

    def _check_stall(self):
        if self._waiting_since is None:
            return
        waited = time.monotonic() - self._waiting_since
        if waited > STALL_WARNING_S:
            topics = ', '.join(LINK_TOPICS[link] for link in self._waiting_for)
            self.get_logger().warning(
                f'period {self.inputs.next_period}: still waiting for the {topics} sample of period '
                f'{self.follower.needed_period(self.inputs.next_period)} (check the relays and the vehicles they '
                'carry)', throttle_duration_sec=STALL_WARNING_S)

    def _publish_diagnostics(self, stamp, u):
        status = DiagnosticStatus(name=f'platoon/vehicle_{self.index}', hardware_id=self.frame_id)
        inputs = self.inputs
        values = {'period': inputs.next_period, 'control_mps2': u}
        values.update({f'rejected_{key}': count for key, count in inputs.rejected.items()})
        values.update({'substituted_readings': inputs.substituted, 'non_finite_controls': self.non_finite_controls,
                       'start_time_conflicts': self.start_time_conflicts})
        problems = []
        if sum(inputs.rejected.values()) + self.start_time_conflicts:
            problems.append(f'rejected {sum(inputs.rejected.values()) + self.start_time_conflicts} inputs')
        if self.non_finite_controls:
            problems.append(f'fail-safe control in {self.non_finite_controls} periods')
        if self.is_leader:
            message = f'leader, profile {self.leader.kind}'
        elif self.law != 'paper':
            follower = self.follower
            message = f'controller {self.law}'
            values['controller'] = self.law
            if self.law != 'acc':
                values.update({f'predecessor_{key}': value for key, value in follower.counts.items()})
            if self.law == 'path':
                values.update({f'leader_{key}': value for key, value in follower.leader_counts.items()})
            rejected = sum(follower.counts[key] + follower.leader_counts[key] for key in REJECTIONS)
            if rejected:
                problems.append(f'rejected {rejected} link samples')
        else:
            follower = self.follower
            counts = follower.counts
            message = follower.mode
            values['controller'] = self.law
            if follower.mode != COOPERATIVE:
                problems.append(f'since period {follower.mode_since}: {follower.mode_reason}')
            values.update({'mode': follower.mode, 'mode_since_period': follower.mode_since,
                           'mode_reason': follower.mode_reason, 'mode_changes': follower.mode_changes})
            values.update({f'predecessor_{key}': value for key, value in counts.items()})
            values.update({f'last_{key}': value for key, value in self.follower.last.items()})
        status.level = DiagnosticStatus.WARN if problems else DiagnosticStatus.OK
        status.message = '; '.join([message] + problems)
        status.values = [KeyValue(key=key, value=str(value)) for key, value in values.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = stamp
        self._diag_pub.publish(msg)


def _model_layout():
    return MultiArrayLayout(dim=[MultiArrayDimension(label='gamma,drag', size=2, stride=2)])


def _model_of(msg):
    """The VehicleModel of a ``model`` message ``[gamma, drag]``, or None if it is not two finite
    values >= 0."""
    if len(msg.data) != 2 or not all(math.isfinite(x) and x >= 0.0 for x in msg.data):
        return None
    return VehicleModel(float(msg.data[0]), float(msg.data[1]))


def main(args=None):
    """Run one vehicle until SIGINT or SIGTERM; exit status 2 (one line on stderr) on a bad parameter
    or a predecessor model it refuses to follow."""
    parse_node_args(__doc__, args)
    rclpy.init(args=args)
    sys.exit(run_nodes(lambda nodes: nodes.append(VehicleNode()), bad_input=ParameterError))


if __name__ == '__main__':
    main()
