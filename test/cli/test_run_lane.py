"""
Lane events through the ROS graph.

A vehicle leaves, a vehicle merges (lockstep), and the graph publishes what the offline simulator
computes, bit for bit. Only the vehicles next to the event reconfigure: the plant moves the
vehicles, each vehicle node and its relay follow the predecessor schedule that ``platoon run``
derives from the scenario's events (docs/architecture.md).
"""
import shutil
from test.cli.summaries import differences
from test.cli.test_run_graph import platoon_run
from test.core.scenarios import SCENARIO_DIR

import numpy as np
from platoon_ros.core.metrics import summary
from platoon_ros.core.scenario import load_scenario
from platoon_ros.core.simulator import simulate_sampled
from platoon_ros.graph.recorded import decoded, last_statuses, open_bag
from platoon_ros.nodes import interfaces as ifc
import pytest
import yaml

pytestmark = pytest.mark.slow


@pytest.mark.parametrize('base,event,options', [
    ('paper_leave', {'at_s': 1.0, 'leave': 3}, ()),
    ('paper_merge', {'at_s': 1.0, 'merge': 6, 'behind': 2}, ('--composed', '--record', 'BAG')),
])
def test_a_lane_event_through_the_graph_is_the_offline_run(process_group, tmp_path, base, event,
                                                           options):
    for source in SCENARIO_DIR.glob('*.yaml'):
        shutil.copy(source, tmp_path)
    path = tmp_path / f'{base}_short.yaml'
    path.write_text(
        yaml.safe_dump({
            'extends': base,
            'name': f'{base}_short',
            'duration_s': 3.0,
            'events': [event]
        }))
    options = [str(tmp_path / 'bag') if option == 'BAG' else option for option in options]
    # With --record, platoon run also checks the bag: a vehicle outside the lane publishes nothing.
    run_summary, truth = platoon_run(process_group, tmp_path, base, path, *options)
    scenario = load_scenario(path)
    expected = simulate_sampled(scenario)
    assert np.array_equal(truth['u'][:-1], expected.u[:-1]), 'controls differ from the offline run'
    assert np.array_equal(truth['y'], expected.y) and np.array_equal(truth['v'], expected.v)
    # The graph's summary pairs the vehicles in lane order, as the offline one does.
    assert differences(summary(scenario, expected), run_summary) == []
    assert run_summary['collision'] is False and run_summary['min_gap_m'] > 0.0
    assert np.nanmin(expected.gaps_m) > 0.0
    if '--record' in options:
        # The relays drop the old predecessor's controls in flight as the offline links do: no
        # vehicle receives one to reject as stale.
        with open_bag(tmp_path / 'bag') as bag:
            statuses = last_statuses(decoded(bag, [ifc.DIAGNOSTICS])[ifc.DIAGNOSTICS])
        stale = {name: status['values']['predecessor_stale'] for name, status in statuses.items()
                 if 'predecessor_stale' in status['values']}
        assert len(stale) == scenario.n_vehicles - 1 and not any(stale.values()), stale
