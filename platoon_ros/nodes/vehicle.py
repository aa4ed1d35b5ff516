"""
vehicle: one vehicle of the platoon, the leader (index 0) or a follower (index k >= 1).

The node moves messages to and from its law, a platoon_ros.core.law.VehicleLaw chosen once: the
leader's profile (platoon_ros.core.leader.Leader) for index 0, else the follower law of its
``controller`` parameter from platoon_ros.core.follower.FOLLOWER_LAWS: ``paper`` (default), ``u_k =
u_{k-1}(t - theta) + u_k^l`` (platoon_ros.core.follower), or a comparison law of
platoon_ros.core.baselines (``acc``, ``ploeg``, ``path``, gains ``acc.*``, ``ploeg.*``,
``path.*``). Once per control period it publishes the law's control on ``control``, stamped with
the sample time. Its inputs are the readings its law needs (a follower's ``gap``, ``gap_rate``,
``speed``; the leader's ``speed``, which triggers its period) and the links its law needs, each
through a delay relay: the predecessor's control (``predecessor_control``; not acc) and, for path,
the leader's control and speed (``leader_control``, ``leader_speed``) of the same period. It learns
the models its law needs from latched ``model`` topics (``predecessor_model``, path also
``leader_model``) and publishes its own.

Periods are computed in order. In lockstep a follower waits for each link's sample of period
``n - theta/period`` until it has it or that relay's watermark for t_n says it will not come in
time (the plant waits for every control and the relays' releases follow the ticks, so this is
deterministic). In realtime it waits for them at most ``realtime_wait_s`` after its own readings
are in (or until the next period's readings are); at ``pace`` R < 1 (platoon_ros.core.pacing) every
duration is simulated time, from the run's start on /plant/start_time (the wait takes
``realtime_wait_s / R`` of wall time), and how late its speed readings come against their stamps is
its slip (``slip_*`` on /diagnostics). What a law does without a sample (the paper's
holds the last one for up to ``hold_limit_s``, then drives autonomously; a comparison law holds the
newest) is the law's; its mode, when it began and why are on /diagnostics, published at once when
the mode changes, and in the log. Every reading goes through the checks of
platoon_ros.core.inputs.PeriodInputs, every link's samples through those of LinkSamples. In a
run (a ``run_id``) the links are taken only from the run's own DDS participants
(platoon_ros.nodes.admission); the messages of any other publisher are refused, counted per link
on /diagnostics (``foreign_<link topic>``).
"""
import functools
import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped
from platoon_ros.core.baselines import ControllerConfig, GAIN_SECTIONS, LAWS
from platoon_ros.core.controller import ControlTerms, FollowerGains
from platoon_ros.core.follower import follower_law, FollowerOptions, LawConfig
from platoon_ros.core.inputs import period_of, PeriodInputs
from platoon_ros.core.lane import next_in_lane, predecessor_at, schedule_from_flat
from platoon_ros.core.law import COOPERATIVE
from platoon_ros.core.leader import Leader, LeaderProfile
from platoon_ros.core.pacing import PacedClock, Slip, SLIP_SETTLE_S
from platoon_ros.core.scenario import controller_from_dict, leader_from_dict, ScenarioError
from platoon_ros.core.timing import Timing
from platoon_ros.core.vehicle_model import VehicleConstants, VehicleModel
from platoon_ros.nodes import _cdr
from platoon_ros.nodes import interfaces as ifc
from platoon_ros.nodes.admission import RunAdmission
from platoon_ros.nodes.membership import READY_POLL_S, RunMembership
from platoon_ros.nodes.parameters import declare, declare_settings, ParameterError, read_settings
from platoon_ros.nodes.spin import parse_node_args, request_shutdown, run_nodes
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

# Realtime: a node that learns the start time this long after it joins the running platoon (s).
JOIN_AFTER_S = 0.5
# A lockstep follower that waits longer than this for its predecessor's control says so (s, wall).
STALL_WARNING_S = 5.0
# The topic of each reading a law may need (platoon_ros.core.inputs keys), and how to read its
# value.
READING_TOPICS = {'gap': (ifc.GAP, _cdr.range_value), 'rate': (ifc.GAP_RATE, _cdr.vector_x),
                  'speed': (ifc.SPEED, _cdr.vector_x)}
# The topic and message type of each link a law may need (its relay's output).
LINK_TOPICS = {'predecessor': ifc.PREDECESSOR_CONTROL, 'leader_control': ifc.LEADER_CONTROL,
               'leader_speed': ifc.LEADER_SPEED}
# The latched topic each model a law may need comes on (without a predecessor schedule).
MODEL_TOPICS = {'predecessor': ifc.PREDECESSOR_MODEL, 'leader': ifc.LEADER_MODEL}


class VehicleNode(Node):
    """
    One vehicle: parameters, its law (a core VehicleLaw).

    And the topics of platoon_ros.nodes.interfaces.
    """

    def __init__(self, **node_options):
        super().__init__('vehicle', **node_options)
        self._read_parameters()
        self.membership = RunMembership(self)
        law = self.law
        self.inputs = PeriodInputs(self.period_ns, law.READINGS)
        self._early_samples = []  # (link, stamp ns, value) received before t0 was known
        self.start_time_conflicts = 0
        self.non_finite_controls = 0
        # lockstep: each relay's newest watermark (ns)
        self._watermark_ns = dict.fromkeys(law.LINKS, -1)
        self._waiting_for = ()
        self._next_diagnostics_ns = 0
        self._waiting_since = None
        self._deadline_timer = None
        self.exit_code = 0
        self._control_pub = self.create_publisher(AccelStamped, ifc.CONTROL, ifc.PERIODIC_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, ifc.DIAGNOSTICS,
                                               ifc.DIAGNOSTICS_QOS)
        model_pub = self.create_publisher(Float64MultiArray, ifc.MODEL, ifc.LATCHED_QOS)
        model_pub.publish(Float64MultiArray(
            layout=_model_layout(), data=[float(self.model.gamma), float(self.model.drag)]))
        self._model_pub = model_pub
        self.create_subscription(ifc.MESSAGE_TYPES[ifc.START_TIME], ifc.START_TIME,
                                 self._on_start_time, ifc.LATCHED_QOS)
        # Per-period topics are read raw: the few fields needed, straight from the bytes
        # (nodes/_cdr.py); bytes that are not little-endian CDR are refused and counted.
        self.rejected_encoding = _cdr.Rejections(self.get_logger())
        guard = self.rejected_encoding.guard
        for key in law.READINGS:
            topic, value_of = READING_TOPICS[key]
            self.create_subscription(
                ifc.MESSAGE_TYPES[topic], topic,
                guard(topic, functools.partial(self._on_reading, key, value_of)), ifc.PERIODIC_QOS,
                raw=True)
        # The links only from the run's own participants (platoon_ros.nodes.admission).
        self.admission = RunAdmission(self, self.membership.run_id)
        self._link_subs = [
            self.admission.subscribe(
                ifc.MESSAGE_TYPES[LINK_TOPICS[link]], LINK_TOPICS[link],
                guard(LINK_TOPICS[link], functools.partial(self._on_link_sample, link)),
                ifc.PERIODIC_QOS, raw=True)
            for link in law.LINKS
        ]
        for role in law.MODELS:
            if role == 'predecessor' and self.schedule is not None:
                self._subscribe_scheduled_models()
            else:
                self.create_subscription(Float64MultiArray, MODEL_TOPICS[role],
                                         functools.partial(self._on_model, role), ifc.LATCHED_QOS)
        if self.mode == 'lockstep' and law.LINKS:
            self.create_timer(1.0, self._check_stall, clock=rclpy.clock.Clock())
        self._ready_timer = self.create_timer(
            READY_POLL_S, self._announce_if_ready, clock=rclpy.clock.Clock()
        )
        self._announce_if_ready()

    # --- parameters ------------------------------------------------------------------------------
    def _read_parameters(self):
        name = self.get_name()
        self.index = declare(self, 'index', 1, 'position in the string, 0 = leader', 0, 100_000)
        timing = read_settings(self, Timing)
        self.mode, period_s = timing.mode, timing.control_period_s
        self.clock = PacedClock(timing.pace)
        constants = read_settings(self, VehicleConstants)
        self.realtime_wait_s = declare(
            self, 'realtime_wait_s', 0.5 * period_s,
            "realtime: longest wait for the predecessor's control after the own "
            'readings are in (s; default: half the control period)', 0.0, 60.0)
        self.diagnostics_period_s = declare(
            self, 'diagnostics_period_s', 1.0,
            "period of the /diagnostics status, on the stamps' clock (s)", 1e-3, 3600.0)
        self.fail_safe_control_mps2 = declare(
            self, 'fail_safe_control_mps2', -5.0,
            'control published for a period whose law gives a non-finite value '
            '(m/s^2, a braking command)', -1e3, 0.0)
        self.model = VehicleModel(constants.gamma, constants.drag)
        self.period_s = period_s
        self.period_ns = ifc.seconds_to_ns(period_s)
        # realtime: how late (simulated time) the own speed readings came against their stamps,
        # from SLIP_SETTLE_S after the period the node started at (a node that joins a running
        # platoon is first sent the history of its topics: late by design, not by the machine)
        self.slip = Slip(self.period_ns)
        self._slip_from_ns = None
        self.frame_id = f'vehicle_{self.index}'
        self.schedule = None
        if self.index == 0:
            self.law = Leader(self._read_leader(), period_s)
            return
        gains = read_settings(self, FollowerGains)
        terms = read_settings(self, ControlTerms)
        options = read_settings(self, FollowerOptions)
        flat = declare(
            self, 'predecessor_schedule', Parameter.Type.INTEGER_ARRAY,
            'lane events (lockstep): the '
            'predecessors over the run, [0, vehicle, from_period, vehicle, ...], vehicle -1 '
            'outside the '
            'lane; unset: predecessor_model') or []
        try:
            self.schedule = schedule_from_flat(flat) or None
        except ValueError as error:
            raise ParameterError(name, 'predecessor_schedule', str(error)) from None
        if self.schedule is not None and self.mode != 'lockstep':
            raise ParameterError(
                name, 'predecessor_schedule',
                f'expected lockstep mode (the schedule is in periods '
                f'of sim time), got mode {self.mode}')
        controller = self._read_controller()
        leader_speed0 = declare(
            self, 'leader_initial_speed_mps', LawConfig.leader_speed0_mps,
            "path: the leader's speed at t = 0, the leader links' history before t = theta (m/s)",
            0.0, 1e4)
        self.law = follower_law(
            LawConfig(self.model, timing.delay_periods, period_s, timing.history, controller,
                      gains, terms, options, leader_speed0))
        if self.schedule is not None and not self.law.LANE_EVENTS:
            raise ParameterError(
                name, 'predecessor_schedule', 'expected a law that follows lane events (paper), '
                f'got controller {controller.law}')

    def _read_controller(self):
        """
        Return the ``controller`` law and every comparison law's gains.

        Validated as the scenario's ``controller`` section is
        (platoon_ros.core.scenario.controller_from_dict).
        """
        raw = {
            'law': declare(
                self, 'controller', ControllerConfig.law,
                "control law: the paper's, or a comparison law "
                '(platoon_ros.core.baselines)', choices=LAWS)
        }
        for section, cls in GAIN_SECTIONS.items():
            raw[section] = declare_settings(self, cls, f'{section}.')
        try:
            return controller_from_dict(raw, source=self.get_name())
        except ScenarioError as err:
            parameter = err.field.removeprefix('controller.')
            raise ParameterError(self.get_name(),
                                 'controller' if parameter == 'law' else parameter,
                                 err.message) from None

    def _read_leader(self):
        """
        Return the leader profile of the ``leader.*`` parameters.

        Validated as the scenario's ``leader`` section is; only the chosen profile's fields are
        read.
        """
        raw = declare_settings(self, LeaderProfile, 'leader.')
        try:
            return leader_from_dict(raw, source=self.get_name(), select=True)
        except ScenarioError as err:
            raise ParameterError(self.get_name(), f'leader.{err.field.removeprefix("leader.")}',
                                 err.message) from None

    # --- callbacks -------------------------------------------------------------------------------
    def _on_start_time(self, msg):
        t0_ns = ifc.stamp_ns(msg.clock)
        if not self.inputs.start(t0_ns):
            self.start_time_conflicts += 1
            self.get_logger().error(
                f'ignoring a second start time {t0_ns} ns on {ifc.START_TIME}: the run started '
                f'at {self.inputs.t0_ns} ns (two plants on this ROS domain?)')
            return
        if self.mode == 'realtime':
            self.clock.t0_ns = t0_ns
            self._join_if_running(t0_ns)
            settle = round(SLIP_SETTLE_S / self.period_s)
            self._slip_from_ns = self.inputs.stamp_ns(self.inputs.next_period + settle)
        for link, stamp, value in self._early_samples:
            self._add_sample(link, stamp, value)
        self._early_samples = []
        self._advance()

    def _join_if_running(self, t0_ns):
        """
        Realtime: a node started (or restarted) after the run began starts at the current period.

        From the current measurements, instead of replaying the readings it was sent since t0.
        """
        current = (self.clock.sim_ns(time.time_ns()) - t0_ns) // self.period_ns
        if current * self.period_s <= JOIN_AFTER_S:
            return
        self.inputs.skip_to(current)
        self.law.join_at(current)
        self.get_logger().warning(
            f'joining the running platoon at period {current} ({current * self.period_s:.2f} s '
            'after its start)')

    def _on_reading(self, key, value_of, data):
        """
        Return a reading ``key`` (platoon_ros.core.inputs).

        Offer it and compute what is complete.
        """
        stamp = _cdr.stamp_ns(data)
        if key == 'speed' and self._slip_from_ns is not None and stamp >= self._slip_from_ns:
            self.slip.add(self.clock.sim_ns(time.time_ns()) - stamp)
        reason = self.inputs.offer(stamp, key, value_of(data))
        if reason is not None:
            self.get_logger().warning(f'rejected a {key} reading stamped {stamp} ns ({reason})',
                                      throttle_duration_sec=1.0)
            return
        self._advance()

    def _on_link_sample(self, link, data):
        """Return a sample (or, in lockstep, a watermark) from the relay of ``link``."""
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
        reason = self.law.add_sample(link, period_of(stamp, self.inputs.t0_ns, self.period_ns),
                                     value)
        if reason is not None:
            self.get_logger().warning(
                f'rejected a {LINK_TOPICS[link]} sample stamped {stamp} ns ({reason})',
                throttle_duration_sec=1.0)

    def _model(self, msg, whose):
        """
        Return the VehicleModel of a ``model`` message.

        Or None (logged) if it is not two finite values >= 0.
        """
        model = _model_of(msg)
        if model is None:
            self.get_logger().error(
                f'ignoring {whose} model {list(msg.data)}: expected [gamma, drag], finite and >= 0'
            )
        return model

    def _on_model(self, role, msg):
        """
        Return the latched model of the ``predecessor`` or the ``leader``.

        The law may refuse a predecessor.
        """
        model = self._model(msg, f'a {role}')
        if model is None:
            return
        refusal = self.law.refusal(model) if role == 'predecessor' else None
        if refusal is not None:
            self.get_logger().error(f'refusing to drive: {refusal}')
            self.exit_code = 2
            request_shutdown(self.context)
            return
        self.law.set_model(role, model)
        self._announce_if_ready()
        self._advance()

    def _subscribe_scheduled_models(self):
        """With a predecessor schedule: the model of every vehicle it names."""
        self._scheduled_models = {}
        self._scheduled_source = None
        for source in sorted({source for _, source in self.schedule if source >= 0}):
            self.create_subscription(Float64MultiArray,
                                     f'{ifc.vehicle_namespace(source)}/{ifc.MODEL}',
                                     functools.partial(self._on_scheduled_model,
                                                       source), ifc.LATCHED_QOS)
        if self.schedule[0][1] < 0:  # outside the lane at the start: no readings before it merges
            start = next_in_lane(self.schedule, 0)
            self.inputs.skip_to(2**62 if start is None else start)

    def _on_scheduled_model(self, source, msg):
        model = self._model(msg, f"vehicle {source}'s")
        if model is None:
            return
        self._scheduled_models[source] = model
        self._announce_if_ready()
        self._advance()

    def _announce_if_ready(self):
        """
        Say that this vehicle is ready once it knows every model its law needs.

        Say that this vehicle is ready (platoon_ros.nodes.membership) when it can take part.

        That is once it knows every model its law needs (with a predecessor schedule, those of
        every scheduled predecessor) and each link it listens to has a publisher of the run (its
        relay is matched and has said it is ready, platoon_ros.nodes.admission); polled until then.
        """
        if self.schedule is None:
            known = self.law.models_known()
        else:
            known = set(self._scheduled_models) >= {
                source for _, source in self.schedule if source >= 0}
        if known and all(self.admission.has_run_publisher(sub) for sub in self._link_subs):
            self._ready_timer.cancel()
            self.membership.announce_ready()

    def _follow_schedule(self, n):
        """
        With a predecessor schedule.

        Follow the predecessor it gives for period n (retargeting the law when it changes); False
        while that predecessor's model is not in yet.
        """
        source = predecessor_at(self.schedule, n)
        if source == self._scheduled_source:
            return True
        model = self._scheduled_models.get(source)
        if model is None:
            return False
        if self._scheduled_source is None and n == 0:
            self.law.set_model('predecessor', model)
        else:
            self.law.retarget(n, model, f'following vehicle {source} from period {n} (lane event)')
            self.get_logger().info(f'period {n}: following vehicle {source} (lane event)')
        self._scheduled_source = source
        return True

    # --- the law, period by period ---------------------------------------------------------------
    def _advance(self, give_up=False):
        """
        Compute every period whose inputs are in, in order.

        ``give_up``: the realtime wait for the link samples of the next period is over.
        """
        inputs, law = self.inputs, self.law
        while inputs.complete(inputs.next_period):
            n = inputs.next_period
            if self.schedule is not None and not self._follow_schedule(n):
                return
            if not law.models_known():
                return
            missing = law.missing(n)
            if self.mode == 'lockstep':
                # Each relay's watermark at t_n: what is not in by now will not come in time.
                waiting = (tuple(link for link in missing
                                 if self._watermark_ns[link] < inputs.stamp_ns(n)) if missing else
                           ())
            else:
                waiting = () if give_up or inputs.complete(n + 1) else missing
            self._waiting_for = waiting
            if waiting:
                if self._waiting_since is None:
                    self._waiting_since = time.monotonic()  # s, for the stall warning
                    if self.mode == 'realtime':
                        self._deadline_timer = self.create_timer(
                            self.clock.wall_s(self.realtime_wait_s), self._wait_is_over,
                            clock=rclpy.clock.Clock())
                return
            give_up = False
            self._waiting_since = None
            if self._deadline_timer is not None:
                self.destroy_timer(self._deadline_timer)
                self._deadline_timer = None
            readings = inputs.take(n)
            mode = law.mode
            control = law.control(n, *[readings[key] for key in law.READINGS])
            mode_changed = law.mode != mode
            if mode_changed:
                self._log_mode(n, control.mode)
            u = float(control.u)
            if not math.isfinite(u):
                self.non_finite_controls += 1
                self.get_logger().error(
                    f'period {n}: the law gave {u} (readings {readings}); publishing the '
                    f'fail-safe control {self.fail_safe_control_mps2} m/s^2',
                    throttle_duration_sec=1.0)
                u = self.fail_safe_control_mps2
            stamp = inputs.stamp_ns(n)
            self._control_pub.publish(_cdr.stamped_vector(stamp, self.frame_id, u))
            if stamp >= self._next_diagnostics_ns or mode_changed:
                self._publish_diagnostics(ifc.to_stamp(stamp), u)
                self._next_diagnostics_ns = stamp + ifc.seconds_to_ns(self.diagnostics_period_s)

    def _log_mode(self, n, mode):
        # rclpy wants one severity per logging call site.
        text = f'period {n}: {mode}: {self.law.status().reason}'
        if mode == COOPERATIVE:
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
                f'period {self.inputs.next_period}: still waiting for the {topics} sample of '
                'period '
                f'{self.law.needed_period(self.inputs.next_period)} (check the relays and the '
                'vehicles they '
                'carry)', throttle_duration_sec=STALL_WARNING_S)

    def _publish_diagnostics(self, stamp, u):
        status = DiagnosticStatus(name=f'platoon/vehicle_{self.index}', hardware_id=self.frame_id)
        inputs = self.inputs
        values = {'period': inputs.next_period, 'control_mps2': u, 'mode': self.law.mode}
        values.update({f'rejected_{key}': count for key, count in inputs.rejected.items()})
        values.update({
            'rejected_encoding': self.rejected_encoding.count,
            'substituted_readings': inputs.substituted,
            'non_finite_controls': self.non_finite_controls,
            'start_time_conflicts': self.start_time_conflicts
        })
        foreign = {LINK_TOPICS[link]: self.admission.refused(sub.topic_name)
                   for link, sub in zip(self.law.LINKS, self._link_subs)}
        values.update({f'foreign_{topic}': count for topic, count in foreign.items()})
        if self.mode == 'realtime':
            values.update(self.slip.values())
        problems = []
        rejected = sum(
            inputs.rejected.values()) + self.rejected_encoding.count + self.start_time_conflicts
        if rejected:
            problems.append(f'rejected {rejected} inputs')
        if sum(foreign.values()):
            problems.append(f'refused {sum(foreign.values())} link messages from publishers '
                            "outside the run's plan")
        if self.non_finite_controls:
            problems.append(f'fail-safe control in {self.non_finite_controls} periods')
        law = self.law.status()
        values.update(law.values)
        problems.extend(law.problems)
        status.level = DiagnosticStatus.WARN if problems else DiagnosticStatus.OK
        status.message = '; '.join([law.message] + problems)
        status.values = [KeyValue(key=key, value=str(value)) for key, value in values.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = stamp
        self._diag_pub.publish(msg)

    def destroy_node(self):
        """Destroy the admitted link subscriptions, then the node."""
        self.admission.destroy()
        super().destroy_node()


def _model_layout():
    return MultiArrayLayout(dim=[MultiArrayDimension(label='gamma,drag', size=2, stride=2)])


def _model_of(msg):
    """
    Return the VehicleModel of a ``model`` message ``[gamma, drag]``.

    Or None if it is not two finite values >= 0.
    """
    if len(msg.data) != 2 or not all(math.isfinite(x) and x >= 0.0 for x in msg.data):
        return None
    return VehicleModel(float(msg.data[0]), float(msg.data[1]))


def main(args=None):
    """
    Run one vehicle until SIGINT or SIGTERM.

    Exit status 2 (one line on stderr) on a bad parameter or a predecessor model it refuses to
    follow.
    """
    parse_node_args(__doc__, args)
    rclpy.init(args=args)
    sys.exit(run_nodes(lambda nodes: nodes.append(VehicleNode()), bad_input=ParameterError))


if __name__ == '__main__':
    main()
