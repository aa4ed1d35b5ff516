"""
Bags of platoon runs written without a ROS graph, from the offline simulator.

With the topics, stamps and log times a bag of ``platoon run --record`` (lockstep) has: for quick
tests of ``platoon report`` and of bad input.
"""
import math
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, TwistStamped
import numpy as np
from platoon_ros.bag import ros_qos
from platoon_ros.bag.writer import BagWriter
from platoon_ros.core.delay import link_status_values, LinkStatistics
from platoon_ros.core.scenario import load_scenario
from platoon_ros.core.simulator import simulate_sampled
from platoon_ros.graph.scenarios import scenario_yaml
from platoon_ros.nodes import interfaces as ifc
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, Range
from std_msgs.msg import Float64MultiArray, String

#: Relay statistics the written bags carry on /diagnostics, for every link
#: (:func:`link_statistics`).
LINK_STATISTICS = {
    'received': 100,
    'delivered': 99,
    'dropped': 1,
    'late': 0,
    'held': 0,
    'lost_random': 1,
    'delay_mean_s': 0.25,
    'delay_p50_s': 0.25,
    'delay_p99_s': 0.25,
    'delay_max_s': 0.25
}


def link_statistics():
    """
    Return a link's LinkStatistics with :data:`LINK_STATISTICS`.

    100 messages received, 1 lost at random, the other 99 delivered 0.25 s after they were sent, as
    drawn.
    """
    stats = LinkStatistics()
    stats.received, stats.dropped, stats.lost_random = 100, 1, 1
    for i in range(99):
        stats.record_delivery(0.25, 0.25, False, i)
    return stats


def write_simulated_bag(path: Path, scenario_path: Path, duration_s: float, *,
                        ground_truth: bool = True, scenario: bool = True,
                        chunk_size_bytes: int = 1 << 20, plant_status: bool = True,
                        vehicles: bool = True, t0_ns: int = 0, clock: bool = True):
    """
    Simulate ``scenario_path`` for ``duration_s`` and write the run as a recorded bag at ``path``.

    Every period n: /clock, the ground truth (y, v of every vehicle and the u of period n - 1),
    each vehicle's readings (speed, gap, gap rate; noise-free) and control stamped ``n * period``
    (no readings nor controls at the final state nor of a vehicle outside the lane), each
    follower's lane predecessor's control ``theta`` later; /plant/start_time (t0 = 0), the scenario
    YAML and each vehicle's model first, one /diagnostics status per link (:data:`LINK_STATISTICS`)
    at the end. Log times are sim time, as the recorder of a lockstep run writes them: the stamp of
    the last /clock written (0 before the first). The readings are not the float32 LIDAR model of
    the plant: a vehicle node replaying this bag computes other controls than the simulator's.

    :param ground_truth: write /plant/ground_truth; ``scenario``: write /platoon/scenario;
        ``plant_status``: the plant's final status (without it, the bag of an interrupted run).
    :param chunk_size_bytes: the writer's chunk size (small ones leave many chunks to cut).
    :param vehicles: write the vehicles' readings, controls and predecessor controls (without
        them: /clock, the ground truth and the latched topics only, a bag quick to write).
    :param t0_ns: the stamp of period 0 (ns; /plant/start_time): 0 as in lockstep, or a wall time
        as a realtime run stamps.
    :param clock: write /clock (a lockstep run's bag); without it the bag is a realtime run's
        (platoon_ros.graph.recorded.recorded_mode).
    :return: the :class:`~platoon_ros.core.simulator.SimResult` written.
    """
    sc = load_scenario(scenario_path).with_duration(duration_s)
    result = simulate_sampled(sc)
    period_ns = ifc.seconds_to_ns(sc.control_period_s)
    n, rows = sc.n_vehicles, len(result.t)
    ns = [ifc.vehicle_namespace(k) for k in range(n)]
    controls = [f'{s}/{ifc.CONTROL}' for s in ns]
    predecessor = [f'{s}/{ifc.PREDECESSOR_CONTROL}' for s in ns[1:]]
    types = {ifc.START_TIME: 'rosgraph_msgs/msg/Clock', ifc.CLOCK: 'rosgraph_msgs/msg/Clock',
             ifc.DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
             **{f'{s}/{ifc.MODEL}': 'std_msgs/msg/Float64MultiArray' for s in ns},
             **{f'{s}/{ifc.SPEED}': 'geometry_msgs/msg/TwistStamped' for s in ns},
             **{f'{s}/{ifc.GAP}': 'sensor_msgs/msg/Range' for s in ns[1:]},
             **{f'{s}/{ifc.GAP_RATE}': 'geometry_msgs/msg/TwistStamped' for s in ns[1:]},
             **{topic: 'geometry_msgs/msg/AccelStamped' for topic in controls + predecessor}}
    if not clock:
        del types[ifc.CLOCK]
    if ground_truth:
        types[ifc.GROUND_TRUTH] = 'sensor_msgs/msg/JointState'
    if scenario:
        types[ifc.SCENARIO] = 'std_msgs/msg/String'
    qos = {
        ifc.CLOCK: ifc.CLOCK_QOS,
        ifc.DIAGNOSTICS: ifc.DIAGNOSTICS_QOS,
        ifc.START_TIME: ifc.LATCHED_QOS,
        ifc.SCENARIO: ifc.LATCHED_QOS,
        **{
            f'{s}/{ifc.MODEL}': ifc.LATCHED_QOS
            for s in ns
        }
    }
    log_ns = 0  # sim time: the last /clock written
    with BagWriter(path, chunk_size_bytes=chunk_size_bytes) as writer:
        for topic, type_name in types.items():
            writer.add_topic(topic, type_name,
                             [ros_qos.to_bag_qos(qos.get(topic, ifc.PERIODIC_QOS))])

        def write(topic, msg):
            nonlocal log_ns
            if topic == ifc.CLOCK:
                log_ns = ifc.stamp_ns(msg.clock)
            if topic in types:
                writer.write(topic, serialize_message(msg), log_ns)

        write(ifc.SCENARIO, String(data=scenario_yaml(str(scenario_path), sc)))
        for k in range(n):
            write(f'{ns[k]}/{ifc.MODEL}',
                  Float64MultiArray(data=[float(sc.model.gamma[k]),
                                          float(sc.model.drag[k])]))
        write(ifc.START_TIME, Clock(clock=ifc.to_stamp(t0_ns)))
        for row in range(rows):
            stamp = ifc.to_stamp(t0_ns + row * period_ns)
            write(ifc.CLOCK, Clock(clock=stamp))
            # the plant's effort: u of the period before
            commanded = result.u[row - 1] if row else [math.nan] * n
            truth = JointState(name=[f'vehicle_{k}' for k in range(n)],
                               position=result.y[row].tolist(), velocity=result.v[row].tolist(),
                               effort=list(map(float, commanded)))
            truth.header.stamp = stamp
            write(ifc.GROUND_TRUTH, truth)
            if row == rows - 1 or not vehicles:
                continue
            # a vehicle outside the lane is silent
            inside = [True] + [p >= 0 for p in result.predecessors[row]]
            for k in range(n):
                if not inside[k]:
                    continue
                write(f'{ns[k]}/{ifc.SPEED}', _twist(stamp, result.v[row, k]))
                if k > 0:
                    gap = Range(range=float(result.gaps_m[row, k - 1]))
                    gap.header.stamp = stamp
                    write(f'{ns[k]}/{ifc.GAP}', gap)
                    write(f'{ns[k]}/{ifc.GAP_RATE}',
                          _twist(stamp, result.rel_speeds_mps[row, k - 1]))
                write(controls[k], _accel(stamp, result.u[row, k]))
            sent = row - sc.delay_periods
            if sent >= 0:
                # each relay forwards its follower's lane predecessor at the sent period
                for k in range(1, n):
                    ahead = result.predecessors[sent, k - 1]
                    if ahead >= 0:
                        write(predecessor[k - 1],
                              _accel(ifc.to_stamp(t0_ns + sent * period_ns),
                                     result.u[sent, ahead]))
        values = link_status_values(link_statistics(), sc.links, held=0, mode='lockstep',
                                    seed=sc.seed)
        statuses = [DiagnosticStatus(name=f'platoon/link_{k - 1}_{k}', values=[
            KeyValue(key=key, value=value) for key, value in values.items()]) for k in range(1, n)]
        # The plant's final status, as it ends a run (nodes/plant.py): the periods it integrated.
        statuses += [] if not plant_status else [
            DiagnosticStatus(
                name='platoon/plant', message='the run is complete', values=[
                    KeyValue(key='periods', value=str(rows - 1)),
                    KeyValue(key='saturated', value=str(
                        [int(k) for k in np.flatnonzero(result.saturated)])),
                    KeyValue(key='late_controls', value=str([0] * n)),
                    KeyValue(key='silent_periods', value=str([0] * n))
                ])
        ]
        diagnostics = DiagnosticArray(status=statuses)
        diagnostics.header.stamp = ifc.to_stamp(t0_ns + (rows - 1) * period_ns)
        write(ifc.DIAGNOSTICS, diagnostics)
    return result


def _twist(stamp, x):
    msg = TwistStamped()
    msg.header.stamp = stamp
    msg.twist.linear.x = float(x)
    return msg


def _accel(stamp, u):
    msg = AccelStamped()
    msg.header.stamp = stamp
    msg.accel.linear.x = float(u)
    return msg
