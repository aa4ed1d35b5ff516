"""
The plant's record of a run (its ``output_path``, a bag) read back as ``platoon run`` reads it.

With the reader ``platoon report`` uses (platoon_ros.graph.recorded.ground_truth, plant_output).
"""
import math
from test.core.scenarios import shipped

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from platoon_ros.bag import ros_qos
from platoon_ros.bag.decode import type_name
from platoon_ros.bag.writer import BagWriter
from platoon_ros.core.simulator import simulate_sampled
from platoon_ros.graph.errors import GraphError
from platoon_ros.graph.recorded import plant_output
from platoon_ros.nodes import _cdr
from platoon_ros.nodes import interfaces as ifc
import pytest
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

T0_NS = 5_000_000_000          # the run's start time (ROS time, ns)
WALL_NS = 1_800_000_000_000_000_000


def write_record(path, scenario, result, periods=None, first_effort=None, status_periods=None):
    """
    Write a plant record of ``result`` as the plant node does.

    /plant/start_time, the ground truth of ``periods`` (default: every row; effort the u of the row
    before, NaN at period 0 unless ``first_effort``), the final status saying ``status_periods``
    (default: the last row).
    """
    n, period_ns = scenario.n_vehicles, ifc.seconds_to_ns(scenario.control_period_s)
    names = tuple(f'vehicle_{k}' for k in range(n))
    rows = len(result.t)
    with BagWriter(path) as bag:
        for topic, qos in ((ifc.START_TIME, ifc.LATCHED_QOS), (ifc.GROUND_TRUTH, ifc.PERIODIC_QOS),
                           (ifc.DIAGNOSTICS, ifc.DIAGNOSTICS_QOS)):
            bag.add_topic(topic, type_name(ifc.MESSAGE_TYPES[topic]), [ros_qos.to_bag_qos(qos)])
        bag.write(ifc.START_TIME, serialize_message(Clock(clock=ifc.to_stamp(T0_NS))), WALL_NS)
        for p in (range(rows) if periods is None else periods):
            effort = result.u[p - 1] if p else ([math.nan] *
                                                n if first_effort is None else first_effort)
            bag.write(
                ifc.GROUND_TRUTH,
                _cdr.joint_state(T0_NS + p * period_ns, names,
                                 result.y[p].tolist(), result.v[p].tolist(),
                                 list(map(float, effort))), WALL_NS + (p + 1) * 1_000_000)
        status = DiagnosticStatus(
            name='platoon/plant', values=[
                KeyValue(key='periods',
                         value=str(rows - 1 if status_periods is None else status_periods)),
                KeyValue(key='late_controls', value=str([0] * n)),
                KeyValue(key='silent_periods', value=str([2] * n))
            ])
        bag.write(ifc.DIAGNOSTICS, serialize_message(DiagnosticArray(status=[status])),
                  WALL_NS + (rows + 1) * 1_000_000)


@pytest.fixture(scope='module')
def run():
    scenario = shipped('paper_baseline', duration_s=0.5)
    return scenario, simulate_sampled(scenario)


def test_the_record_gives_the_ground_truth_with_the_commanded_controls_of_every_period(
        run, tmp_path):
    scenario, result = run
    write_record(tmp_path / 'truth', scenario, result)
    record = plant_output(tmp_path / 'truth', scenario)
    truth = record.truth
    assert np.array_equal(truth.t, result.t) and np.array_equal(truth.y, result.y)
    assert np.array_equal(truth.v, result.v)
    # Row n's u is the effort of period n + 1's message: the controls commanded at period n.
    assert np.array_equal(truth.u[:-1], result.u[:-1]) and np.isnan(truth.u[-1]).all()
    assert np.allclose(np.diff(truth.wall_s), 1e-3, rtol=0.0,
                       atol=1e-6), 'the log time of each period'
    assert record.per_vehicle(
        'silent_periods').tolist() == [2] * scenario.n_vehicles and truth.warnings == []


def test_a_record_that_lost_a_period_or_ends_early_is_an_error(run, tmp_path):
    scenario, result = run
    rows = len(result.t)
    write_record(tmp_path / 'gap', scenario, result, periods=[p for p in range(rows) if p != 20])
    with pytest.raises(
            GraphError,
            match="the plant's record is not whole: /plant/ground_truth: period 20 is missing"):
        plant_output(tmp_path / 'gap', scenario)
    write_record(tmp_path / 'short', scenario, result, status_periods=rows + 9)
    with pytest.raises(GraphError,
                       match=f'{rows} periods of ground truth, the run had {rows + 10}'):
        plant_output(tmp_path / 'short', scenario)


def test_an_older_plants_effort_is_refused(run, tmp_path):
    scenario, result = run
    write_record(tmp_path / 'old', scenario, result, first_effort=[0.0] * scenario.n_vehicles)
    with pytest.raises(GraphError, match='period 0: expected effort NaN'):
        plant_output(tmp_path / 'old', scenario)
