"""
plant: the physical world of the platoon.

It steps the core's World (platoon_ros.core.world, the offline simulator's too: the RK4 plant, the
actuator limits and saturation, the lane and its events, the seeded sensor model, collisions) with
each vehicle's latest control, publishes every vehicle's readings (speedometer, and the follower's
LIDAR gap and relative speed) and the ground truth, and ends the run at its duration or at a
collision (gap <= 0).

lockstep (sim time)
    The plant owns /clock. For period n it publishes /clock = t_n, the readings and the ground
    truth stamped t_n, then waits until every vehicle's control stamped t_n is in; only then it
    integrates one period and moves on. A run is deterministic and as fast as the graph allows.
realtime (wall time at ``pace`` R, platoon_ros.core.pacing)
    The plant ticks on the absolute grid of wall times t0 + n * period / R: each tick integrates
    the last period with the newest control each vehicle sent (a control that missed its period is
    counted as late and the previous one held; before period 0, the control that holds the
    vehicle's initial speed), then publishes the readings stamped ``t0 + n *
    period`` (simulated time). A tick computes from the clock which period is due, so a late tick
    does not shift the grid: the periods it missed are stepped at once. How late each tick came
    against its grid point (simulated time) is the run's slip (core.pacing.Slip, in the final
    status: ``slip_*``, with ``tick_wall_s``, the wall time from period 0 to the last period).

Recording backpressure. In lockstep with ``recorders`` > 0 the plant starts period n only once
that many recorders have acknowledged on /recorder/progress the ground truth of period n - W
(platoon_ros.nodes.interfaces.recorder_window_periods), and at the end it waits until they hold the
last period: a recorder that falls behind holds the run instead of losing messages
(docs/architecture.md, "Recording").

Scene. Every ``markers_period_s`` of run time the plant publishes the platoon as a
visualization_msgs/MarkerArray on /plant/markers (a box per vehicle at its position, coloured by
its state: the rule and the layout are platoon_ros.core.scene's, the message
platoon_ros.nodes.markers'), for RViz's and Foxglove's 3D panels; the modes come from the
vehicles' statuses on /diagnostics, the lane and the watchdog from the plant's own world.

With ``actuation_lag_s`` tau > 0 each vehicle's applied input follows its (clipped) command through
the core plant's first-order lag, as in the offline simulator.

Watchdog (the rule is platoon_ros.core.watchdog's). In realtime a vehicle whose newest control is
more than ``watchdog_s`` older than the period (by its stamp) is *silent*: its node died, hangs or
lost its link. The plant then applies ``fail_safe_mps2`` to it (its own emergency controller
braking it, with no reverse) until a fresh control comes, logs both changes and lists the silent
vehicles on its /diagnostics status (``platoon/plant``, every ``diagnostics_period_s`` and at each
change); the run goes on. In lockstep the plant waits for every control, so a silent vehicle stops
the run: after ``lockstep_timeout_s`` of wall time without the controls of the current period the
plant ends the run with an error that names the vehicles it waits for, and exits with status 3.

The run starts once every vehicle subscribes to its readings (and ``clock_subscribers`` nodes to
/clock, and ``recorders`` nodes, named ``recorder...``, to every platoon topic that has publishers
and to /platoon/scenario, so that a bag holds every topic from period 0 and the scenario its report
needs),
publishing its start time ``t0`` latched on /plant/start_time. The ground truth of period n,
stamped t_n, carries y(n), v(n) and in ``effort`` the controls commanded for period n - 1 (before
the actuator limits; NaN at period 0). At the end (duration reached or collision) the plant
publishes its final status and, with ``output_path`` set, writes what it published on
/plant/start_time, /plant/ground_truth and that status as a bag there (platoon_ros.bag.writer, each
message's log time the wall time it was published), which ``platoon run`` reads as ``platoon
report`` reads a recorded bag (platoon_ros.graph.recorded.ground_truth); then the process exits.

Before the start the plant also waits until it has heard its run on /platoon/run and every node of
``ready_nodes`` has said on /platoon/ready that it is ready for that run
(platoon_ros.nodes.membership: a vehicle once it knows the models its law needs, a relay once its
topics exist), so that a node slow to start delays the run instead of missing its first periods.
In a run (a ``run_id``) the controls are taken only from the run's own DDS participants
(platoon_ros.nodes.admission): the messages of any other publisher are refused, counted per vehicle
on /diagnostics (``foreign_controls``, also in the final status).
"""
import math
from pathlib import Path
import re
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, TwistStamped
import numpy as np
from platoon_ros.bag import ros_qos
from platoon_ros.bag.decode import type_name
from platoon_ros.bag.writer import BagWriter
from platoon_ros.core.fields import key, settings
from platoon_ros.core.lane import Lane, LaneEvent, LEAVE, MERGE
from platoon_ros.core.pacing import PacedClock, Slip
from platoon_ros.core.plant import ActuatorLimits
from platoon_ros.core.protocol import control_fault, CONTROL_FAULTS, fault_text
from platoon_ros.core.scenario import PlantSettings
from platoon_ros.core.scene import scene, status_mode, vehicle_states
from platoon_ros.core.sensors import SensorNoise
from platoon_ros.core.timing import CLOCK_KEYS, Timing
from platoon_ros.core.vehicle_model import VehicleConstants, VehicleModel
from platoon_ros.core.watchdog import RealtimeControls
from platoon_ros.core.world import World
from platoon_ros.nodes import _cdr
from platoon_ros.nodes import interfaces as ifc
from platoon_ros.nodes.admission import RunAdmission
from platoon_ros.nodes.markers import SceneMarkers
from platoon_ros.nodes.membership import RunMembership
from platoon_ros.nodes.parameters import declare, ParameterError, read_settings
from platoon_ros.nodes.spin import parse_node_args, request_shutdown, run_nodes
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, Range

# How often the plant checks, before the start, whether every subscriber is there (s, wall).
READY_POLL_S = 0.05
# How often the plant says which nodes it still waits for before the start (s, wall).
READY_LOG_S = 5.0
#: radiation_type of the gap readings (sensor_msgs/Range; a LIDAR is an infrared range finder).
LIDAR_RADIATION = Range.INFRARED
_RECORDED = re.compile(ifc.RECORD_REGEX)
# How long the plant waits for the last messages to be acknowledged before it exits (s).
FINAL_ACK_TIMEOUT_S = 2.0
#: The longest one realtime tick may spend stepping the periods it missed (s, wall); the next tick
#: steps the rest. The executor stays responsive meanwhile: controls that arrive are used, and a
#: signal is noticed before platoon_ros.nodes.spin's escalation would interrupt the callback.
CATCH_UP_S = 0.2


class PlantNode(Node):
    """The plant simulator node."""

    def __init__(self, **node_options):
        super().__init__('plant', **node_options)
        self._read_parameters()
        if self.output_path and Path(self.output_path).exists():
            raise ParameterError(
                self.get_name(), 'output_path', f'{self.output_path} already exists; expected a '
                'new bag directory')
        self.membership = RunMembership(self)
        self._ready = self.membership.ready_nodes()
        self._waiting_logged_s = time.monotonic()
        n = self.vehicle_count
        self.world = World(self.y0, self.v0, self.model, self.limits, self.period_s, self.substeps,
                           self.actuation_lag_s, self.noise, self.seed, self.lane)
        self.t0_ns = None
        self.clock = PacedClock(self.pace)
        self.slip = Slip(self.period_ns)    # realtime: how late the ticks came (simulated time)
        self._period0_wall_ns = None        # realtime: wall time of period 0 and of the last tick
        self._last_tick_wall_ns = None
        self._early_ns = self.period_ns // 100
        self._controls = {}
        # Applied controls of the last period (m/s^2). Before period 0 every vehicle cruises at its
        # initial speed: a realtime vehicle whose control misses period 0 holds that cruise (a held
        # 0 would coast it for a period, a jolt the string then carries for seconds).
        self._latest = self.world.cruise_controls()
        # commanded controls of the last period (m/s^2), for the ground truth
        self._commanded = np.full(n, np.nan)
        # realtime: late controls held, silent vehicles braked (its counts stay 0 in lockstep)
        self.realtime = RealtimeControls(n, self.period_s, self.watchdog_s, self.fail_safe_mps2)
        # lockstep: wall time (s) the current period began to wait
        self._waiting_since = None
        self._next_status_period = 0
        # output_path: (topic, wall time (ns), bytes) of what goes into it
        self._published = []
        # recorder -> stamp (ns) of the newest ground truth it holds
        self._recorded_ns = {}
        self._held = False                  # lockstep: the current period waits for the recorders
        # lockstep: the run ended, waiting for the recorders' last ack
        self._closing = False
        self.finished = False
        self.exit_code = 0
        ns = [f'{self.namespace_prefix}{k}' for k in range(n)]
        self._speed_pubs = [
            self.create_publisher(TwistStamped, f'{s}/{ifc.SPEED}', ifc.PERIODIC_QOS) for s in ns
        ]
        self._gap_pubs = [
            self.create_publisher(Range, f'{s}/{ifc.GAP}', ifc.PERIODIC_QOS) for s in ns[1:]
        ]
        self._rate_pubs = [
            self.create_publisher(TwistStamped, f'{s}/{ifc.GAP_RATE}', ifc.PERIODIC_QOS)
            for s in ns[1:]
        ]
        # controls that are not little-endian CDR
        self.rejected_encoding = _cdr.Rejections(self.get_logger())
        self.refused_controls = dict.fromkeys(CONTROL_FAULTS, 0)  # controls against the protocol
        # The controls only from the run's own participants (platoon_ros.nodes.admission).
        self.admission = RunAdmission(self, self.membership.run_id)
        self._control_subs = [
            self.admission.subscribe(
                AccelStamped, f'{s}/{ifc.CONTROL}',
                self.rejected_encoding.guard(f'{s}/{ifc.CONTROL}', self._control_callback(k)),
                ifc.PERIODIC_QOS, raw=True)
            for k, s in enumerate(ns)
        ]
        self._truth_pub = self.create_publisher(JointState, ifc.GROUND_TRUTH, ifc.PERIODIC_QOS)
        self._start_pub = self.create_publisher(Clock, ifc.START_TIME, ifc.LATCHED_QOS)
        self._diag_pub = self.create_publisher(DiagnosticArray, ifc.DIAGNOSTICS,
                                               ifc.DIAGNOSTICS_QOS)
        self._clock_pub = self.create_publisher(Clock, ifc.CLOCK,
                                                ifc.CLOCK_QOS) if self.mode == 'lockstep' else None
        # The 3D scene (platoon_ros.core.scene) every markers_period_s; modes from /diagnostics.
        self._marker_every = (max(1, round(self.markers_period_s / self.period_s))
                              if self.markers_period_s else 0)
        self._modes = {}
        if self._marker_every:
            self._scene = SceneMarkers(n)
            self._marker_pub = self.create_publisher(ifc.MESSAGE_TYPES[ifc.MARKERS], ifc.MARKERS,
                                                     ifc.MARKERS_QOS)
            self.create_subscription(DiagnosticArray, ifc.DIAGNOSTICS, self._on_diagnostics,
                                     ifc.DIAGNOSTICS_QOS)
        self._gated = self.mode == 'lockstep' and self.recorders > 0
        # Per period: 3 readings per follower and the leader's speed, a control per vehicle, a
        # relayed control per relay, /clock and the ground truth.
        self.recorder_window = ifc.recorder_window_periods(4 * n + self.clock_subscribers)
        if self._gated:
            self.create_subscription(ifc.MESSAGE_TYPES[ifc.RECORDER_PROGRESS],
                                     ifc.RECORDER_PROGRESS, self._on_recorder_progress,
                                     ifc.LATCHED_QOS, raw=True)
        self._names = tuple(f'vehicle_{k}' for k in range(n))
        self._lidar_frames = [f'vehicle_{k}/lidar' for k in range(1, n)]
        self._wall = rclpy.clock.Clock()
        self._ready_timer = self.create_timer(READY_POLL_S, self._start_when_ready,
                                              clock=self._wall)
        if self.mode == 'lockstep':
            self.create_timer(min(1.0, self.lockstep_timeout_s / 4), self._check_lockstep_progress,
                              clock=self._wall)

    def _read_parameters(self):
        name = self.get_name()
        n = declare(self, 'vehicle_count', 6, 'number of vehicles, leader included', 2, 100_000)
        self.vehicle_count = n
        timing = read_settings(self, Timing, keys=CLOCK_KEYS)
        self.mode, self.period_s, self.pace = timing.mode, timing.control_period_s, timing.pace
        self.period_ns = ifc.seconds_to_ns(self.period_s)
        self.duration_s = declare(self, 'duration_s', 100.0, 'length of the run (s)', 1e-6, 1e9)
        plant = read_settings(self, PlantSettings)
        self.substeps, self.actuation_lag_s, self.seed = (
            plant.integration_substeps, plant.actuation_lag_s, plant.seed)

        def per_vehicle(param, count, default, description, positive=False, minimum=0.0):
            """
            Return a list parameter of ``count`` values (or one for all).

            Each >= ``minimum`` (or > 0).
            """
            values = declare(self, param, [default] * count, description)
            if len(values) == 1:
                values = values * count
            if len(values) != count:
                raise ParameterError(
                    name, param, f'expected {count} values (or one for all), got {len(values)}')
            bad = [x for x in values if (x <= 0.0 if positive else x < minimum)]
            if bad:
                raise ParameterError(
                    name, param, f'expected values {"> 0" if positive else f">= {minimum}"}, '
                    f'got {bad[0]}')
            return np.array(values, dtype=float)

        self.model = VehicleModel(
            *(per_vehicle(key(spec), n, spec.default,
                          f"{spec.metadata['description']} of each vehicle, leader first")
              for spec in settings(VehicleConstants)))
        gaps = per_vehicle('initial_gaps_m', n - 1, 2.0, 'initial gaps of followers 1..n (m)',
                           positive=True)
        self.v0 = per_vehicle('initial_speeds_mps', n, 10.0, 'initial speeds (m/s), leader first')
        self.y0 = -np.concatenate(([0.0], np.cumsum(gaps)))
        positions = declare(
            self, 'initial_positions_m', Parameter.Type.DOUBLE_ARRAY, 'initial positions (m), '
            'leader first; unset: from initial_gaps_m (set with vehicles outside the lane)') or []
        if positions:
            if len(positions) != n:
                raise ParameterError(name, 'initial_positions_m',
                                     f'expected {n} values, got {len(positions)}')
            self.y0 = np.array(positions, dtype=float)
        outside = declare(self, 'outside', Parameter.Type.INTEGER_ARRAY,
                          'vehicles outside the lane at t = 0 '
                          '(platoon_ros.core.lane)') or []
        flat = declare(
            self, 'lane_events', Parameter.Type.INTEGER_ARRAY,
            'lane events [period, vehicle, behind, '
            '...]: behind -1 for a vehicle that leaves, else the vehicle it merges behind') or []
        if len(flat) % 3:
            raise ParameterError(
                name, 'lane_events', f'expected triples [period, vehicle, behind, ...], got '
                f'{len(flat)} values')
        events = [
            LaneEvent(at_s=p * self.period_s, period=p, kind=LEAVE if j < 0 else MERGE, vehicle=k,
                      behind=j) for p, k, j in zip(flat[::3], flat[1::3], flat[2::3])
        ]
        bad = [k for k in list(outside) + [e.vehicle for e in events] if not 0 < k < n]
        if bad:
            raise ParameterError(name,
                                 'lane_events' if not set(bad) <= set(outside) else 'outside',
                                 f'expected follower indices 1..{n - 1}, got {bad[0]}')
        self.lane = Lane(n, outside, events) if (outside or events) else None
        self.limits = read_settings(self, ActuatorLimits)
        self.noise = read_settings(self, SensorNoise)
        self.output_path = declare(
            self, 'output_path', '', 'new bag directory for what the plant published on '
            '/plant/start_time, /plant/ground_truth and its final status; empty: nowhere')
        self.markers_period_s = declare(self, 'markers_period_s', 0.1, 'period of the 3D scene '
                                        'on /plant/markers, of run time (s); 0: none', 0.0, 3600.0)
        self.clock_subscribers = declare(
            self, 'clock_subscribers', 0,
            'nodes that must subscribe to /clock before the run starts', 0, 100_000)
        self.ready_nodes = set(
            declare(
                self, 'ready_nodes', Parameter.Type.STRING_ARRAY, 'nodes (fully qualified '
                'names) that must say on /platoon/ready that they are ready, for this '
                'run, before the run starts') or [])
        self.recorders = declare(
            self, 'recorders', 0, "nodes besides the graph's own, named recorder..., "
            'that must subscribe to every platoon topic with publishers and to /platoon/scenario '
            'before the run starts (bag recorders of platoon run, which publishes the scenario)',
            0, 100)
        self.namespace_prefix = declare(self, 'namespace_prefix', '/vehicle_',
                                        'vehicle k lives in <namespace_prefix><k>')
        self.watchdog_s = declare(
            self, 'watchdog_s', 0.5, 'realtime: a vehicle whose newest control is this much '
            'older than the period is silent and gets fail_safe_mps2 (s)', 1e-3, 3600.0)
        self.fail_safe_mps2 = declare(self, 'fail_safe_mps2', -3.0,
                                      'control applied to a silent vehicle (m/s^2, '
                                      'braking)', -1e3, 0.0)
        self.lockstep_timeout_s = declare(
            self, 'lockstep_timeout_s', 30.0, 'lockstep: wall time the plant waits '
            'for the controls of a period before it ends the run (s)', 1e-3, 1e6)
        self.diagnostics_period_s = declare(
            self, 'diagnostics_period_s', 1.0, 'period of the platoon/plant status '
            'on /diagnostics, of run time (s)', 1e-3, 3600.0)
        self.n_periods = int(round(self.duration_s / self.period_s))

    # --- start -----------------------------------------------------------------------------------
    def _start_when_ready(self):
        waiting = sorted(self.ready_nodes -
                         self._ready) + ([] if self.membership.joined else [ifc.RUN])
        if waiting:
            if time.monotonic() - self._waiting_logged_s > READY_LOG_S:
                self._waiting_logged_s = time.monotonic()
                self.get_logger().info(
                    f'not starting yet: waiting for {", ".join(waiting[:5])}'
                    f'{f" and {len(waiting) - 5} more" if len(waiting) > 5 else ""} '
                    f'(/platoon/ready, /platoon/run)')
            return
        unmatched = self._unmatched()
        if unmatched:
            if time.monotonic() - self._waiting_logged_s > READY_LOG_S:
                self._waiting_logged_s = time.monotonic()
                self.get_logger().info(
                    f'not starting yet: endpoints not matched: {", ".join(unmatched[:5])}'
                    f'{f" and {len(unmatched) - 5} more" if len(unmatched) > 5 else ""}'
                )
            return
        self._ready_timer.cancel()
        if self.mode == 'lockstep':
            self.t0_ns = 0
        else:
            # The tick timer's grid is the run's: t0 is the grid point one period before its first
            # tick, and tick n comes at wall t0 + n * period / pace.
            tick = self.create_timer(self.period_s / self.pace, self._realtime_tick,
                                     clock=self._wall)
            self.t0_ns = (self._wall.now().nanoseconds + tick.time_until_next_call()
                          - ifc.seconds_to_ns(self.period_s / self.pace))
            self.clock.t0_ns = self.t0_ns
            self._period0_wall_ns = time.time_ns()
        start = serialize_message(Clock(clock=ifc.to_stamp(self.t0_ns)))
        self._publish_recorded(self._start_pub, ifc.START_TIME, start)
        self.get_logger().info(
            f'run starts: {self.vehicle_count} vehicles, {self.duration_s:g} s, {self.mode}'
            f'{f", pace {self.pace:g}" if self.mode == "realtime" else ""}')
        self._publish_period()

    def _unmatched(self):
        """
        Say what the plant's endpoints still wait for before the run starts, one phrase each.

        A vehicle's readings without their vehicle (and recorders), a control without its vehicle
        (one that said it is ready for the run: platoon_ros.nodes.admission), /clock without every
        relay, a topic without its recorders.
        """
        wanted = [
            (p, 1 + self.recorders) for p in self._speed_pubs + self._gap_pubs + self._rate_pubs
        ]
        wanted += [(p, self.recorders) for p in (self._truth_pub, self._start_pub, self._diag_pub)]
        if self._clock_pub is not None:
            wanted.append((self._clock_pub, self.clock_subscribers + self.recorders))
        missing = [
            f'{p.topic_name} has {p.get_subscription_count()} of {count} subscribers'
            for p, count in wanted
            if p.get_subscription_count() < count
        ]
        missing += [
            f'{sub.topic_name} has no publisher of the run'
            for sub in self._control_subs
            if not self.admission.has_run_publisher(sub)
        ]
        if self.count_subscribers(ifc.SCENARIO) < self.recorders:
            missing.append(f'{ifc.SCENARIO} has fewer than {self.recorders} subscribers')
        if self.recorders and not missing:
            missing = [f'{topic} is not recorded yet' for topic in self._topics_without_recorder()]
        return missing

    def _topics_without_recorder(self):
        """
        Return the platoon topics that too few recorders subscribe to yet.

        The platoon topics (RECORD_REGEX) with publishers that fewer than ``recorders`` nodes named
        ``recorder...`` subscribe to yet: a recorder that matched late would miss their first
        messages beyond the publishers' history (a relay's output carries two messages a period in
        lockstep).
        """
        missing = []
        for topic, _ in self.get_topic_names_and_types():
            if not _RECORDED.fullmatch(topic) or not self.count_publishers(topic):
                continue
            recorders = sum(
                info.node_name.startswith('recorder')
                for info in self.get_subscriptions_info_by_topic(topic))
            if recorders < self.recorders:
                missing.append(topic)
        return missing

    # --- one period ------------------------------------------------------------------------------
    @property
    def period(self):
        """Return the current period's index, the world's."""
        return self.world.period

    def _stamp_ns(self):
        return self.t0_ns + self.period * self.period_ns

    def _stamp(self):
        return ifc.to_stamp(self._stamp_ns())

    def _publish_period(self):
        """
        Publish /clock, the readings and the ground truth of the current period (the world's).

        The readings go out as serialized bytes (platoon_ros.nodes._cdr): the same messages,
        without building Python message objects each period.
        """
        self._held = False
        stamp_ns = self._stamp_ns()
        if self._clock_pub is not None:
            self._clock_pub.publish(_cdr.clock(stamp_ns))
        if self._marker_every and self.period % self._marker_every == 0:
            states = vehicle_states(self._modes, self.world.in_lane, self.realtime.silent)
            boxes = scene(self.world.plant.y, states)
            self._marker_pub.publish(self._scene.serialize(stamp_ns, boxes))
        if self.period >= self.n_periods:
            self._publish_truth()
            self._finish('the run is complete')
            return
        gaps, rel, speeds = (values.tolist() for values in self.world.readings())
        inside = self.world.in_lane.tolist()
        # Vehicle by vehicle, so that each can compute while the plant publishes the next one's.
        for k, pub in enumerate(self._speed_pubs):
            if not inside[k]:
                continue  # outside the lane: no readings
            pub.publish(_cdr.stamped_vector(stamp_ns, self._names[k], speeds[k]))
            if k == 0:
                continue
            frame = self._lidar_frames[k - 1]
            self._gap_pubs[k - 1].publish(
                _cdr.range_reading(stamp_ns, frame, LIDAR_RADIATION, math.inf, gaps[k - 1]))
            self._rate_pubs[k - 1].publish(_cdr.stamped_vector(stamp_ns, frame, rel[k - 1]))
        self._publish_truth()

    def _publish_truth(self):
        """
        Return the ground truth of the current period.

        Y, v and the controls commanded for the period before.
        """
        plant = self.world.plant
        self._publish_recorded(
            self._truth_pub, ifc.GROUND_TRUTH,
            _cdr.joint_state(self._stamp_ns(), self._names, plant.y.tolist(), plant.v.tolist(),
                             self._commanded.tolist()))

    def _publish_recorded(self, pub, topic, data):
        """
        Publish the serialized message ``data`` on ``topic`` and, with ``output_path``.

        Keep it for it.
        """
        pub.publish(data)
        if self.output_path:
            wall_ns = time.time_ns()
            self._published.append((topic, self.clock.sim_ns(wall_ns) if self.clock.known
                                    else wall_ns, data))

    def _on_diagnostics(self, msg):
        """Keep each vehicle's mode from its status, for the scene's colours."""
        for status in msg.status:
            found = status_mode(status.name, {kv.key: kv.value for kv in status.values})
            if found is not None:
                self._modes[found[0]] = found[1]

    def _control_callback(self, k):
        def callback(data):
            if self.t0_ns is None or self.finished:
                return
            stamp, value = _cdr.stamp_ns(data), _cdr.vector_x(data)
            fault = control_fault(stamp, value, self.t0_ns, self.period_ns, self.period)
            if fault is not None:
                self._refuse(k, stamp, value, fault)
                return
            n = (stamp - self.t0_ns) // self.period_ns
            if self.mode == 'realtime':
                self.realtime.offer(k, n, value, self.period)
                return
            if n == self.period:
                received = self._controls.setdefault(n, {})
                received[k] = value
                # every vehicle in the lane: step, 0 for the others
                u = self.world.controls(received)
                if u is not None:
                    del self._controls[n]
                    self._step(u)
        return callback

    def _refuse(self, k, stamp, value, fault):
        """
        Return a control the protocol refuses (platoon_ros.core.protocol).

        In lockstep the run ends at once (exit status 3), in realtime it is counted and the
        watchdog treats the vehicle as one that sent nothing.
        """
        self.refused_controls[fault] += 1
        text = fault_text(k, stamp, value, fault)
        if self.mode == 'lockstep':
            self.exit_code = 3
            self._finish(f'PROTOCOL: {text}; a lockstep run cannot go on without its control of '
                         f'period {self.period}')
            return
        self.get_logger().error(text, throttle_duration_sec=1.0)

    def _realtime_tick(self):
        """
        Step every period the grid says is due by now (one when the tick is on time).

        At most :data:`CATCH_UP_S` of wall time per tick: a machine that fell behind catches up
        over several ticks.
        """
        now_wall_ns = time.time_ns()
        now_ns = self.clock.sim_ns(now_wall_ns)
        deadline_ns = time.monotonic_ns() + int(CATCH_UP_S * 1e9)
        # A tick may come a hair before its grid point (rounding of the timer's period in ns).
        while not self.finished and self._stamp_ns() + self.period_ns <= now_ns + self._early_ns:
            self.slip.add(now_ns - (self._stamp_ns() + self.period_ns))
            self._last_tick_wall_ns = now_wall_ns
            self._realtime_step()
            if time.monotonic_ns() > deadline_ns:
                break

    def _realtime_step(self):
        realtime = self.realtime
        u, changed = realtime.controls(self.period, self._latest)
        for k in np.flatnonzero(changed):
            if realtime.silent[k]:
                self.get_logger().warning(
                    f'vehicle {k} is silent: no control for {self.watchdog_s:g} s (its newest '
                    f'is of period {realtime.newest[k]}); applying {self.fail_safe_mps2:g} m/s^2')
            else:
                self.get_logger().info(
                    f'vehicle {k} is back: control of period {realtime.newest[k]}')
        if changed.any() or self.period >= self._next_status_period:
            self._publish_status()
        self._step(u)

    def _step(self, u):
        """
        One period of the world (platoon_ros.core.world) with the controls ``u``.

        Then the next period's messages, in lockstep once the recorders hold enough
        (:meth:`_recorders_allow`).
        """
        self._commanded = u
        self._latest, events = self.world.step(u)
        for _, event, follower in events:
            if event.kind == MERGE:
                self.get_logger().info(
                    f'period {self.period}: vehicle {event.vehicle} merges behind vehicle '
                    f'{event.behind}, ahead of vehicle {follower}')
            else:
                self.get_logger().info(
                    f'period {self.period}: vehicle {event.vehicle} leaves the lane')
        collision = self.world.collision
        if collision is not None:
            self._publish_truth()
            self._finish(
                f'COLLISION: follower {collision.follower} reached its predecessor at t = '
                f'{collision.t_s:.3f} s')
            return
        if self._recorders_allow(self.period):
            self._publish_period()
        else:
            self._held = True

    # --- recording backpressure (lockstep, ``recorders`` > 0) ------------------------------------
    def _recorders_allow(self, n):
        """
        Whether period n may start: without a recording gate always.

        With one once ``recorders`` recorders hold the ground truth of period ``n -
        recorder_window`` (platoon_ros.nodes.interfaces.recorder_window_periods), so that no
        publisher of the graph overwrites a message a recorder has not received yet.
        """
        if not self._gated:
            return True
        return self._recorded_period() >= n - self.recorder_window

    def _recorded_period(self):
        """
        Return the newest period whose ground truth every recorder holds (-1: none yet).

        The newest period whose ground truth every one of ``recorders`` recorders holds (-1: none
        yet).
        """
        if not self._gated or len(self._recorded_ns) < self.recorders or self.t0_ns is None:
            return -1
        newest = sorted(self._recorded_ns.values())[-self.recorders]
        return (newest - self.t0_ns) // self.period_ns

    def _on_recorder_progress(self, data):
        self._recorded_ns[_cdr.frame_id(data)] = _cdr.stamp_ns(data)
        if self._held and self._recorders_allow(self.period):
            self._publish_period()
        elif self._closing and self._recorded_period() >= self.period:
            self._close()

    def _check_lockstep_progress(self):
        """
        Lockstep watchdog (wall clock).

        End the run if the current period waits too long, for controls or for the recorders.
        """
        if self.t0_ns is None or (self.finished and not self._closing):
            return
        now_s = self._wall.now().nanoseconds * 1e-9
        if self._waiting_since is None or self._waiting_since[0] != (self.period,
                                                                     self._recorded_period()):
            self._waiting_since = ((self.period, self._recorded_period()), now_s)
            return
        if now_s - self._waiting_since[1] <= self.lockstep_timeout_s:
            return
        self.exit_code = 3
        if self._held or self._closing:
            reason = (
                'STALLED: the recorder(s) hold the ground truth up to period '
                f'{self._recorded_period()} only, '
                f'period {self.period} waits for period {self.period - self.recorder_window} '
                f'(no progress for {self.lockstep_timeout_s:g} s of wall time)')
            if self._closing:
                self.get_logger().error(reason)
                self._close()
                return
            self._finish(reason, wait_for_recorders=False)
            return
        have = self._controls.get(self.period, {})
        missing = [k for k in range(self.vehicle_count) if k not in have and self.world.in_lane[k]]
        self._finish(
            f'STALLED: no control of period {self.period} from vehicle(s) {missing} within '
            f'{self.lockstep_timeout_s:g} s of wall time; a lockstep run cannot go on without them'
        )

    def _publish_status(self):
        """Return the platoon/plant status: periods, silent vehicles, late controls."""
        silent = [int(k) for k in np.flatnonzero(self.realtime.silent)]
        status = DiagnosticStatus(name='platoon/plant', hardware_id='plant', values=[
            KeyValue(key='period', value=str(self.period)),
            KeyValue(key='silent', value=str(silent)),
            KeyValue(key='silent_periods', value=str(self.realtime.silent_periods.tolist())),
            KeyValue(key='late_controls', value=str(self.realtime.late.tolist())),
            KeyValue(key='rejected_encoding', value=str(self.rejected_encoding.count)),
            KeyValue(key='foreign_controls', value=str(self._foreign_controls())),
            *(KeyValue(key=f'refused_{fault}', value=str(count))
              for fault, count in self.refused_controls.items())])
        refused = sum(self.refused_controls.values()) + sum(self._foreign_controls())
        status.level = DiagnosticStatus.WARN if silent or refused else DiagnosticStatus.OK
        status.message = (f'silent: {silent}, fail-safe {self.fail_safe_mps2:g} m/s^2' if silent
                          else f'running, period {self.period}')
        diag = DiagnosticArray(status=[status])
        diag.header.stamp = self._stamp()
        self._diag_pub.publish(diag)
        self._next_status_period = self.period + max(
            1, int(round(self.diagnostics_period_s / self.period_s)))

    # --- end -------------------------------------------------------------------------------------
    def _finish(self, reason, wait_for_recorders=True):
        """
        End the run: the final status, the record at ``output_path``.

        Then, in lockstep with recorders, wait until they hold the last period (``_close`` when
        they do) so that the bag is whole.
        """
        self.finished = True
        collision = self.world.collision
        failed = collision is not None or self.exit_code != 0
        level = DiagnosticStatus.ERROR if failed else DiagnosticStatus.OK
        if failed:
            self.get_logger().error(reason)
        else:
            self.get_logger().info(reason)
        status = DiagnosticStatus(
            name='platoon/plant', level=level, message=reason, values=[
                KeyValue(key='periods', value=str(self.period)),
                KeyValue(key='saturated',
                         value=str([int(k) for k in np.flatnonzero(self.world.saturated)])),
                KeyValue(key='late_controls', value=str(self.realtime.late.tolist())),
                KeyValue(key='silent_periods', value=str(self.realtime.silent_periods.tolist())),
                KeyValue(key='foreign_controls', value=str(self._foreign_controls())),
                *self._pace_values()
            ])
        diag = DiagnosticArray(status=[status])
        diag.header.stamp = self._stamp()
        self._publish_recorded(self._diag_pub, ifc.DIAGNOSTICS, serialize_message(diag))
        if self.output_path:
            self._write_output()
        if wait_for_recorders and self._gated and self._recorded_period() < self.period:
            self._closing = True  # _on_recorder_progress closes, or the lockstep watchdog gives up
            return
        self._close()

    def _foreign_controls(self):
        """Return the controls refused per vehicle: from publishers outside the run's plan."""
        return [self.admission.refused(sub.topic_name) for sub in self._control_subs]

    def _pace_values(self):
        """Return the final status's pace, slip and tick wall time (realtime only)."""
        if self.mode != 'realtime' or self._period0_wall_ns is None:
            return []
        last = self._last_tick_wall_ns or self._period0_wall_ns
        values = {'pace': f'{self.pace:g}', **self.slip.values(),
                  'tick_wall_s': f'{(last - self._period0_wall_ns) * 1e-9:.6f}'}
        return [KeyValue(key=k, value=v) for k, v in values.items()]

    def _close(self):
        """Wait (bounded) until the last messages are acknowledged, then shut down."""
        self._closing = False
        for pub in (self._truth_pub, self._diag_pub):
            pub.wait_for_all_acked(rclpy.duration.Duration(seconds=FINAL_ACK_TIMEOUT_S))
        request_shutdown(self.context)

    def _write_output(self):
        """
        Write what the plant published on /plant/start_time.

        /plant/ground_truth and its final status to the bag ``output_path``, in publication order,
        each with its time of publication (simulated time in a paced run).
        """
        qos = {ifc.START_TIME: ifc.LATCHED_QOS, ifc.GROUND_TRUTH: ifc.PERIODIC_QOS,
               ifc.DIAGNOSTICS: ifc.DIAGNOSTICS_QOS}
        with BagWriter(self.output_path) as bag:
            for topic, profile in qos.items():
                bag.add_topic(topic, type_name(ifc.MESSAGE_TYPES[topic]),
                              [ros_qos.to_bag_qos(profile)])
            for topic, wall_ns, data in self._published:
                bag.write(topic, data, wall_ns)

    def destroy_node(self):
        """Destroy the admitted control subscriptions, then the node."""
        self.admission.destroy()
        super().destroy_node()


def main(args=None):
    """
    Run the plant until the run ends, SIGINT or SIGTERM.

    Exit status 2 (one line on stderr) on a bad parameter, the node's ``exit_code`` otherwise.
    """
    parse_node_args(__doc__, args)
    rclpy.init(args=args)
    sys.exit(run_nodes(lambda nodes: nodes.append(PlantNode()), bad_input=ParameterError))


if __name__ == '__main__':
    main()
