"""
Topic names, message types, QoS profiles and time conventions of the platoon graph, defined once.

Per-vehicle topics are relative, so each vehicle's namespace (``/vehicle_<k>`` by default) and the
usual remappings apply. docs/interfaces.md lists every topic with its publisher, subscribers and
fields.

Time. Every per-period message is stamped with the *sample time* it belongs to,
``t_n = t0 + n * period`` (ROS time, integer nanoseconds): sim time from the plant's /clock in
lockstep (t0 = 0), wall time in realtime (t0 aligned to a whole period, published latched on
``/plant/start_time``). A node turns a stamp into the period index ``n = stamp_ns // period_ns``
and looks up ``t - theta`` as ``n - theta_ns // period_ns``: exact integer arithmetic, whatever the
link's jitter.
"""
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, KeyValue
from geometry_msgs.msg import AccelStamped, TwistStamped
from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, Range
from std_msgs.msg import Float64MultiArray, Header, String
from visualization_msgs.msg import MarkerArray

# --- per vehicle, relative to its namespace ------------------------------------------------------
#: sensor_msgs/Range, plant -> follower: ``range`` = LIDAR gap ``y_{k-1} - y_k`` (m).
GAP = 'gap'
#: geometry_msgs/TwistStamped, plant -> follower: ``twist.linear.x`` = LIDAR relative speed
#: ``v_{k-1} - v_k`` (m/s).
GAP_RATE = 'gap_rate'
#: geometry_msgs/TwistStamped, plant -> every vehicle: ``twist.linear.x`` = speedometer ``v_k``
#: (m/s).
SPEED = 'speed'
#: geometry_msgs/AccelStamped, vehicle -> plant and relay: ``accel.linear.x`` = control ``u_k``
#: (m/s^2), stamped with the sample time it was computed for.
CONTROL = 'control'
#: geometry_msgs/AccelStamped, relay -> follower: the predecessor's control, original stamp kept.
#: In lockstep the relay also sends *watermarks* on it: ``header.frame_id`` WATERMARK_FRAME,
#: ``accel.linear.x`` NaN, stamp t: every control due by t has been sent before it, so a follower
#: that lacks the one it needs at t knows it will not come in time.
PREDECESSOR_CONTROL = 'predecessor_control'
#: ``header.frame_id`` of a watermark on PREDECESSOR_CONTROL.
WATERMARK_FRAME = 'watermark'
#: geometry_msgs/AccelStamped, relay -> PATH follower: the leader's control ``u_0`` (its CONTROL,
#: through a relay of its own), original stamp kept, with watermarks in lockstep as on
#: PREDECESSOR_CONTROL.
LEADER_CONTROL = 'leader_control'
#: geometry_msgs/TwistStamped, relay -> PATH follower: the leader's speed reading ``v_0`` (its
#: SPEED, through a relay of its own), original stamp kept, with watermarks in lockstep (a
#: TwistStamped with the same header and NaN value: the same CDR layout as on PREDECESSOR_CONTROL).
LEADER_SPEED = 'leader_speed'
#: std_msgs/Float64MultiArray, latched: the vehicle's own model ``[gamma, drag]`` (-, 1/m).
MODEL = 'model'
#: The predecessor's MODEL topic as a follower sees it (remapped to ``/vehicle_<k-1>/model``).
PREDECESSOR_MODEL = 'predecessor_model'
#: The leader's MODEL topic as a PATH follower sees it (remapped to ``/vehicle_0/model``).
LEADER_MODEL = 'leader_model'

# --- global --------------------------------------------------------------------------------------
#: sensor_msgs/JointState, plant: ground truth of every vehicle, one message per period:
#: ``name`` vehicle_<k>, ``position`` y (m), ``velocity`` v (m/s), ``effort`` the u (m/s^2)
#: commanded for the period before (before the actuator limits; NaN at period 0).
GROUND_TRUTH = '/plant/ground_truth'
#: visualization_msgs/MarkerArray, plant, latched (MARKERS_QOS), every ``markers_period_s`` of
#: run time: the platoon as a 3D scene for RViz and Foxglove, in frame MARKER_FRAME; per vehicle
#: k a CUBE (id k) ending at its position y_k, coloured by its state, and a TEXT_VIEW_FACING label
#: (id n + k) ``vehicle_<k>: <state>`` (the rule: platoon_ros.core.scene), namespace MARKER_NS.
MARKERS = '/plant/markers'
#: The frame of MARKERS: x along the road (the positions y, m), z up.
MARKER_FRAME = 'road'
#: Marker.ns of the platoon's markers.
MARKER_NS = 'platoon'
#: rosgraph_msgs/Clock, plant, latched: ``t0`` of the run (ROS time).
START_TIME = '/plant/start_time'
#: std_msgs/String, latched, published by ``platoon run`` for the whole run: the scenario as YAML
#: (``extends`` resolved, overrides applied), so a bag holds everything its report needs.
SCENARIO = '/platoon/scenario'
#: diagnostic_msgs/KeyValue, latched (RUN_QOS), published by ``platoon run`` for the whole run:
#: ``key`` the run id, ``value`` RUN_RUNNING, then RUN_ENDED once the plant has ended the run. The
#: nodes of a run follow it (platoon_ros.nodes.membership).
RUN = '/platoon/run'
RUN_RUNNING = 'running'
RUN_ENDED = 'ended'
#: diagnostic_msgs/KeyValue, latched (READY_QOS), once per node of a run when it has everything it
#: needs to take part: ``key`` the node's fully qualified name, ``value`` its run id (empty outside
#: ``platoon run``). The plant starts the run once every node of its ``ready_nodes`` has said so.
READY = '/platoon/ready'
#: rosgraph_msgs/Clock, plant in lockstep: sim time, advanced one period when every control is in.
CLOCK = '/clock'
#: std_msgs/Header, latched, each recorder -> the lockstep plant: how far the recorder has
#: recorded. ``stamp`` is the sample time of the newest /plant/ground_truth message it has written,
#: which implies every message of the periods before it (docs/architecture.md, "Recording");
#: ``frame_id`` is the recorder's fully qualified node name. Outside RECORD_REGEX: not recorded
#: itself.
RECORDER_PROGRESS = '/recorder/progress'
#: The lockstep plant with ``recorders`` starts period n only once they hold the ground truth of
#: period n - W, W = :func:`recorder_window_periods` (1 to RECORDER_WINDOW_PERIODS). So at most W +
#: 1 periods of any per-period topic are published and not yet received by a recorder: 5 messages
#: of /clock, about 10 of any other (CLOCK_QOS and PERIODIC_QOS keep 200), and a reliable
#: writer never overwrites one a recorder has not received.
RECORDER_WINDOW_PERIODS = 4
#: W is also kept so that W periods of the whole graph's messages stay within this many, half of
#: what Fast DDS's shared-memory port of the recorder's participant queues by default (512): a
#: fuller port drops a message at the transport, and reliability sends it again only at a
#: heartbeat, seconds later, by when the writer may have overwritten it.
RECORDER_BACKLOG_MESSAGES = 256


def recorder_window_periods(messages_per_period):
    """
    Return W of the recording backpressure for a graph of ``messages_per_period``.

    W of the recording backpressure for a graph that publishes ``messages_per_period`` messages a
    period: RECORDER_WINDOW_PERIODS, less for a large graph, at least 1 (period n waits for n - 1).
    """
    return max(
        1, min(RECORDER_WINDOW_PERIODS, RECORDER_BACKLOG_MESSAGES // max(1, messages_per_period)))


#: diagnostic_msgs/DiagnosticArray: a status per vehicle (``platoon/vehicle_<k>``), per link
#: (``platoon/link_<k-1>_<k>``; a PATH follower's leader links ``platoon/leader_control_0_<k>`` and
#: ``platoon/leader_speed_0_<k>``) and for the plant (``platoon/plant``).
DIAGNOSTICS = '/diagnostics'

#: What a recorder records when it is given no selection (full-match regex of topic names): every
#: per-vehicle topic (``/vehicle_<k>/...``), the plant's and ``platoon run``'s topics
#: (``/plant/...``, ``/platoon/...``), /clock and /diagnostics. ``/rosout`` and
#: ``/parameter_events`` are left out.
RECORD_REGEX = r'/vehicle_\d+/.+|/plant/.+|/platoon/.+|/clock|/diagnostics'

MESSAGE_TYPES = {
    GAP: Range,
    GAP_RATE: TwistStamped,
    SPEED: TwistStamped,
    CONTROL: AccelStamped,
    PREDECESSOR_CONTROL: AccelStamped,
    LEADER_CONTROL: AccelStamped,
    LEADER_SPEED: TwistStamped,
    MODEL: Float64MultiArray,
    PREDECESSOR_MODEL: Float64MultiArray,
    LEADER_MODEL: Float64MultiArray,
    GROUND_TRUTH: JointState,
    START_TIME: Clock,
    SCENARIO: String,
    CLOCK: Clock,
    DIAGNOSTICS: DiagnosticArray,
    RECORDER_PROGRESS: Header,
    RUN: KeyValue,
    READY: KeyValue,
    MARKERS: MarkerArray,
}

# --- QoS -----------------------------------------------------------------------------------------
#: Per-period data (readings, controls, ground truth): reliable, and transient local so a node that
#: matches late (start-up) still receives the periods it missed; deep enough for any start-up.
PERIODIC_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Latched facts (a vehicle's model, the run's start time): the last value for every late joiner.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: How long after its process stops asserting it (killed) the /platoon/run writer counts as gone
#: (s): 1.5 s lapsed spuriously at load 48 (the asserting DDS thread got no CPU), and the run's
#: nodes left it.
RUN_LEASE_S = 3.0
#: /platoon/run: latched, with a liveliness lease, so that the nodes of a run learn that ``platoon
#: run`` is gone even when it was killed and could not say that the run ended.
RUN_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     liveliness=LivelinessPolicy.AUTOMATIC,
                     liveliness_lease_duration=Duration(seconds=RUN_LEASE_S))
#: /platoon/ready: latched, every announcement kept (one per node), so that a plant that matches
#: late hears every node that is ready.
READY_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: /clock as the plant publishes it: reliable, so best-effort subscribers (rclpy's TimeSource) and
#: reliable ones (the relays) both match. As deep as PERIODIC_QOS: a tick the shared-memory
#: transport dropped is sent again only at the writer's next heartbeat, and with 10 kept a recorded
#: run lost ticks the plant had overwritten by then (test_recording_backpressure).
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
#: /plant/markers: reliable, the newest scene for every viewer that joins late (RViz's and
#: Foxglove's subscriptions, volatile or not, match it); a scene replaces the one before.
MARKERS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: /diagnostics, as diagnostic_updater publishes it.
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)

#: What a delay relay may carry (its ``message_type`` parameter): a control or a speed reading,
#: both a header then a 6-double vector, so the relay forwards the bytes and writes watermarks
#: alike.
RELAY_MESSAGE_TYPES = {'geometry_msgs/msg/AccelStamped': AccelStamped,
                       'geometry_msgs/msg/TwistStamped': TwistStamped}


def vehicle_namespace(k):
    """Return default namespace of vehicle k."""
    return f'/vehicle_{k}'


def stamp_ns(msg_stamp):
    """Integer nanoseconds of a ``builtin_interfaces/Time``."""
    return msg_stamp.sec * 1_000_000_000 + msg_stamp.nanosec


def to_stamp(ns):
    """``builtin_interfaces/Time`` of integer nanoseconds."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def seconds_to_ns(seconds):
    """Round seconds to integer nanoseconds."""
    return int(round(seconds * 1e9))
