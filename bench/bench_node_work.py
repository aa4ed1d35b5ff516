"""bench_node_work: the Python work of each node per control period, without DDS in between.

Builds the plant, a leader, a follower (vehicle 2) and a relay (link 1 -> 2) of paper_delay's
lockstep plan (platoon_ros.cli.plan.node_plan) in this process, and feeds each one, period after
period, the serialized messages it gets in a run (built beforehand, not timed), by calling its
subscription callbacks directly:

- plant: the six controls of the period (each holding its vehicle's initial speed);
- leader: its speed reading;
- follower: its predecessor's control of period n - theta (as the relay delivers it), then its
  speed, gap and relative-speed readings, in the plant's order;
- relay: the /clock tick, then its predecessor's control of the period.

The start time and the models come through the nodes' own callbacks, as in a run. What each
callback publishes goes to rclpy publishers without subscribers (the node's rclpy publish call
is counted, no delivery: the nodes are built and timed one at a time). Prints microseconds per period (median of ``--repeat`` runs of
``--periods`` periods after a warm-up) per node, and their sum for the 6-vehicle graph: plant,
leader, 5 followers and 5 relays. bench_graph.py's graph/probe ratio compares with this: the
graph costs at least its probe plus this work.

Usage::

    python bench/bench_node_work.py [--periods 3000] [--repeat 5]
"""
import argparse
import dataclasses
import statistics
import time

import rclpy
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

from platoon_ros.cli.common import load
from platoon_ros.cli.plan import node_plan
from platoon_ros.cli.ros_env import allocate_domain_id
from platoon_ros.core.vehicle_model import GRAVITY_MPS2
from platoon_ros.nodes import _cdr
from platoon_ros.nodes.delay_relay import DelayRelay
from platoon_ros.nodes.plant import LIDAR_RADIATION, PlantNode
from platoon_ros.nodes.vehicle import VehicleNode

SCENARIO = 'paper_delay'
WARMUP_PERIODS = 500
FOLLOWER = 2


def build(spec, cls):
    """A node of the plan, as platoon_ros.nodes.composed builds it."""
    cli_args = ['--ros-args', '-r', f"__node:={spec['name']}"]
    for source, target in spec['remappings']:
        cli_args += ['-r', f'{source}:={target}']
    return cls(namespace=spec['namespace'], cli_args=cli_args,
               parameter_overrides=[Parameter(name, value=value) for name, value in spec['parameters'].items()])


def subscription_callback(node, topic_end):
    """The callback of ``node``'s subscription whose topic ends with ``topic_end``."""
    matches = [sub.callback for sub in node.subscriptions if sub.topic_name.endswith(topic_end)]
    if len(matches) != 1:
        raise LookupError(f'{node.get_fully_qualified_name()}: expected one subscription on *{topic_end}, '
                          f'got {len(matches)}')
    return matches[0]


def plant_feed(plan, scenario, period_ns):
    plant = build(next(s for s in plan if s['executable'] == 'plant'), PlantNode)
    model, speeds = scenario.model, scenario.initial_speeds_mps
    hold = [float(model.gamma[k] * GRAVITY_MPS2 + model.drag[k] * speeds[k] ** 2) for k in range(scenario.n_vehicles)]
    callbacks = [subscription_callback(plant, f'/vehicle_{k}/control') for k in range(scenario.n_vehicles)]
    plant._ready_timer.cancel()  # started by hand: there is no subscriber to wait for
    plant.t0_ns = 0
    plant._publish_period()

    def period(n):
        return [(callback, _cdr.stamped_vector(n * period_ns, f'vehicle_{k}', hold[k]))
                for k, callback in enumerate(callbacks)]
    return plant, period


def vehicle_feed(plan, index, period_ns, delay_periods):
    spec = next(s for s in plan if s['executable'] == 'vehicle' and s['parameters']['index'] == index)
    vehicle = build(spec, VehicleNode)
    subscription_callback(vehicle, '/plant/start_time')(Clock())
    speed = subscription_callback(vehicle, 'speed')
    if index == 0:
        return vehicle, lambda n: [(speed, _cdr.stamped_vector(n * period_ns, 'vehicle_0', 10.0))]
    model = Float64MultiArray(data=[0.007, 0.4])
    subscription_callback(vehicle, f'/vehicle_{index - 1}/model')(model)
    gap, rate = subscription_callback(vehicle, 'gap'), subscription_callback(vehicle, 'gap_rate')
    link = subscription_callback(vehicle, 'predecessor_control')
    own, lidar = f'vehicle_{index}', f'vehicle_{index}/lidar'

    def period(n):
        sample = [(link, _cdr.stamped_vector((n - delay_periods) * period_ns, f'vehicle_{index - 1}', 0.0))]
        return (sample if n >= delay_periods else []) + [
            (speed, _cdr.stamped_vector(n * period_ns, own, 10.0)),
            (gap, _cdr.range_reading(n * period_ns, lidar, LIDAR_RADIATION, float('inf'), 10.95)),
            (rate, _cdr.stamped_vector(n * period_ns, lidar, 0.0))]
    return vehicle, period


def relay_feed(plan, index, period_ns):
    spec = next(s for s in plan if s['executable'] == 'delay_relay' and s['namespace'] == f'/vehicle_{index}')
    relay = build(spec, DelayRelay)
    clock, control = subscription_callback(relay, '/clock'), subscription_callback(relay, f'/vehicle_{index - 1}/control')

    def period(n):
        return [(clock, _cdr.clock(n * period_ns)),
                (control, _cdr.stamped_vector(n * period_ns, f'vehicle_{index - 1}', 0.0))]
    return relay, period


def check_progress(name, node, periods):
    """Raise unless ``node`` worked through all ``periods``: the plant stepped, a vehicle computed,
    the relay received (a node stuck waiting would time nothing but its checks)."""
    done = (node.period if isinstance(node, PlantNode) else node.inputs.next_period if isinstance(node, VehicleNode)
            else node.stats.received)
    if done != periods:
        raise RuntimeError(f'{name}: worked through {done} of {periods} periods')


def feed(period, first, periods):
    """Deliver periods ``first`` .. ``first + periods - 1``: every ``(callback, message)`` of
    ``period(n)``, the messages serialized beforehand; returns the time it took (s)."""
    calls = [call for n in range(first, first + periods) for call in period(n)]
    begin = time.perf_counter()
    for callback, message in calls:
        callback(message)
    return time.perf_counter() - begin


def time_per_period_us(period, start, periods, repeat):
    """Median over ``repeat`` runs of ``periods`` periods (us per period); the periods go on
    counting from ``start`` (after the warm-up) so that each is a new one."""
    return statistics.median(1e6 * feed(period, start + i * periods, periods) / periods for i in range(repeat))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--periods', type=int, default=3000, help='periods per timed run (default 3000)')
    parser.add_argument('--repeat', type=int, default=5, help='timed runs per node (default 5)')
    args = parser.parse_args(argv)
    runs = WARMUP_PERIODS + args.periods * args.repeat
    scenario = load(SCENARIO).with_duration((runs + 10) * load(SCENARIO).control_period_s)
    period_ns = int(round(scenario.control_period_s * 1e9))
    plan = [dataclasses.asdict(spec) for spec in node_plan(scenario, 'lockstep')]
    with allocate_domain_id() as lease:
        rclpy.init(domain_id=lease.domain_id)
        try:
            builders = {'plant': lambda: plant_feed(plan, scenario, period_ns),
                        'leader (vehicle 0)': lambda: vehicle_feed(plan, 0, period_ns, scenario.delay_periods),
                        f'follower (vehicle {FOLLOWER})':
                            lambda: vehicle_feed(plan, FOLLOWER, period_ns, scenario.delay_periods),
                        f'relay (link {FOLLOWER - 1} -> {FOLLOWER})': lambda: relay_feed(plan, FOLLOWER, period_ns)}
            results = {}
            for name, builder in builders.items():  # one node at a time: no subscriber of another
                node, period = builder()
                try:
                    feed(period, 0, WARMUP_PERIODS)
                    results[name] = time_per_period_us(period, WARMUP_PERIODS, args.periods, args.repeat)
                    check_progress(name, node, WARMUP_PERIODS + args.periods * args.repeat)
                finally:
                    node.destroy_node()
        finally:
            rclpy.try_shutdown()
    followers = scenario.n_vehicles - 1
    print(f'{SCENARIO}, lockstep, node callbacks called directly (no DDS delivery); median of {args.repeat} runs '
          f'of {args.periods} periods')
    print(f"{'node':<28} {'us/period':>10}")
    for name, us in results.items():
        print(f'{name:<28} {us:10.1f}')
    names = list(results)
    total = results[names[0]] + results[names[1]] + followers * (results[names[2]] + results[names[3]])
    print(f"{f'graph of {scenario.n_vehicles} vehicles':<28} {total:10.1f}   (plant + leader + "
          f'{followers} x (follower + relay))')


if __name__ == '__main__':
    main()
