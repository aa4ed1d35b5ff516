"""
Only the run's own publishers (issue 19, item 4): a publisher outside the plan is refused.

A node that ``platoon run`` did not start (test/foreign_publisher.py: no run id, never ready for
the run) publishes forged controls on ``/vehicle_3/predecessor_control``, stamped on the run's
period grid, from before the run starts to after it ends: vehicle 3 refuses every one of them and
counts them, and the lockstep run's results are the offline simulator's, bit for bit. The foreign
watch neither moves nor stops the run for it (graph/foreign.py: the links of the built-in
followers are refused by their vehicles).
"""
from test.procs import FOREIGN_PUBLISHER, wait_until

import numpy as np
from platoon_ros import graph
from platoon_ros.core.simulator import simulate_sampled
from platoon_ros.graph.scenarios import load
import pytest

DURATION_S = 6.0
START_TIMEOUT_S = 30.0


@pytest.mark.slow
def test_a_publisher_outside_the_plan_is_refused_and_the_results_unchanged(
        process_group, tmp_path, ros_domain, monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', str(ros_domain))
    scenario = load('paper_delay', DURATION_S)
    intruder = process_group.start_python(
        'intruder', str(FOREIGN_PUBLISHER), '--ros-args',
        '-p', 'topic:=/vehicle_3/predecessor_control', '-p', 'value_mps2:=-8.0',
        '-p', f'period_s:={scenario.control_period_s}',
        '-p', f'periods:={round(DURATION_S / scenario.control_period_s)}')
    wait_until(lambda: 'publishing' in intruder.stdout(), START_TIMEOUT_S,
               f'the intruder publishing\n{intruder.output_tail()}')
    result = graph.run('paper_delay', mode='lockstep', layout='per-node', duration_s=DURATION_S,
                       run_dir=tmp_path / 'run')
    assert intruder.running(), f'the intruder stopped during the run\n{intruder.output_tail()}'
    expected = simulate_sampled(scenario)
    assert np.array_equal(result.traces['u'][:-1], expected.u[:-1]), 'controls differ from sim'
    assert np.array_equal(result.traces['y'], expected.y)
    assert set(result.refused) == {'platoon/vehicle_3'}, result.refused
    assert result.refused['platoon/vehicle_3'] > 0
    logs = [path for path in (tmp_path / 'run' / 'logs').rglob('*') if path.is_file()]
    assert any('/vehicle_3/predecessor_control: refused a message from DDS participant'
               in path.read_text(errors='replace') for path in logs), 'no refusal logged'
