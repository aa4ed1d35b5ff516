"""
bench_node_work: the Python work of each node per control period, without DDS in between.

Beside the same node of the bare probe (bench/graph_probe.py).

Builds the plant, a leader, a follower (vehicle 2) and a relay (link 1 -> 2) of paper_delay's
lockstep plan (platoon_ros.graph.plan.node_plan) in this process, and feeds each one, period after
period, the serialized messages it gets in a run (built beforehand, not timed), by calling its
subscription callbacks directly:

- plant: the six controls of the period (each holding its vehicle's initial speed);
- leader: its speed reading;
- follower: its predecessor's control of period n - theta (as the relay delivers it), then its
  speed, gap and relative-speed readings, in the plant's order;
- relay: the /clock tick, then its predecessor's control of the period.

The start time and the models come through the nodes' own callbacks, as in a run. The probe's
nodes get the same messages. What a callback publishes goes to rclpy publishers without
subscribers: the rclpy publish call is counted, no delivery (the nodes are built and timed one at
a time). Prints microseconds per period (median of ``--repeat`` runs of ``--periods`` periods
after a warm-up) per node, for the graph and for the probe, and their sums for the 6-vehicle
graph (plant, leader, 5 followers and 5 relays). The difference of the sums is what the graph's
nodes compute beyond the probe's each period: bench_graph.py's graph/probe ratio cannot be
below 1 + that difference / the probe's wall time per period.

Usage::

    python bench/bench_node_work.py [--periods 3000] [--repeat 5]

(``graph_probe`` and ``bench_graph`` are imported from this file's directory, which Python puts
first on sys.path.)
"""
import argparse
import dataclasses
import shutil
import statistics
import tempfile
import time

from bench_graph import probe_config
import graph_probe
from platoon_ros.core.vehicle_model import GRAVITY_MPS2
from platoon_ros.graph.domains import allocate_domain_id
from platoon_ros.graph.plan import node_plan
from platoon_ros.graph.scenarios import load
from platoon_ros.nodes import _cdr
from platoon_ros.nodes.composed import build_nodes
from platoon_ros.nodes.plant import LIDAR_RADIATION
import rclpy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

SCENARIO = 'paper_delay'
WARMUP_PERIODS = 500
FOLLOWER = 2


def build(spec):
    """Return the node of one plan entry, as the composed runner builds it."""
    return build_nodes([spec])[0]


def subscription_callback(node, topic_end):
    """Return the callback of ``node``'s subscription whose topic ends with ``topic_end``."""
    matches = [sub.callback for sub in node.subscriptions if sub.topic_name.endswith(topic_end)]
    if len(matches) != 1:
        raise LookupError(
            f'{node.get_fully_qualified_name()}: expected one subscription on *{topic_end}, '
            f'got {len(matches)}')
    return matches[0]


def plant_feed(plan, scenario, period_ns, markers_period_s=None):
    """Return the plant of the plan (with ``markers_period_s`` for its default, if given)."""
    spec = next(s for s in plan if s['executable'] == 'plant')
    if markers_period_s is not None:
        spec = {**spec, 'parameters': {**spec['parameters'], 'markers_period_s': markers_period_s}}
    plant = build(spec)
    model, speeds = scenario.model, scenario.initial_speeds_mps
    hold = [
        float(model.gamma[k] * GRAVITY_MPS2 + model.drag[k] * speeds[k]**2)
        for k in range(scenario.n_vehicles)
    ]
    callbacks = [
        subscription_callback(plant, f'/vehicle_{k}/control') for k in range(scenario.n_vehicles)
    ]
    plant._ready_timer.cancel()  # started by hand: there is no subscriber to wait for
    plant.t0_ns = 0
    plant._publish_period()

    def period(n):
        return [(callback, _cdr.stamped_vector(n * period_ns, f'vehicle_{k}', hold[k]))
                for k, callback in enumerate(callbacks)]
    return plant, period, lambda: plant.period


def readings_period(vehicle, index, period_ns, delay_periods):
    """
    Return the messages of period n for ``vehicle``.

    The messages of period n for ``vehicle`` (a leader's speed; a follower's predecessor control of
    n - theta, speed, gap and relative speed).
    """
    speed = subscription_callback(vehicle, 'speed')
    if index == 0:
        return lambda n: [(speed, _cdr.stamped_vector(n * period_ns, 'vehicle_0', 10.0))]
    gap, rate = subscription_callback(vehicle, 'gap'), subscription_callback(vehicle, 'gap_rate')
    link = subscription_callback(vehicle, 'predecessor_control')
    own, lidar = f'vehicle_{index}', f'vehicle_{index}/lidar'

    def period(n):
        sample = [(link,
                   _cdr.stamped_vector((n - delay_periods) * period_ns, f'vehicle_{index - 1}',
                                       0.0))]
        return (sample if n >= delay_periods else []) + [
            (speed, _cdr.stamped_vector(n * period_ns, own, 10.0)),
            (gap, _cdr.range_reading(n * period_ns, lidar, LIDAR_RADIATION, float('inf'), 10.95)),
            (rate, _cdr.stamped_vector(n * period_ns, lidar, 0.0))]
    return period


def relay_period(relay, index, period_ns):
    """
    Return the messages of period n for the relay of link index - 1 -> index.

    The tick, the control.
    """
    clock = subscription_callback(relay, '/clock')
    control = subscription_callback(relay, f'/vehicle_{index - 1}/control')
    return lambda n: [(clock, _cdr.clock(n * period_ns)),
                      (control, _cdr.stamped_vector(n * period_ns, f'vehicle_{index - 1}', 0.0))]


def vehicle_feed(plan, index, period_ns, delay_periods):
    spec = next(s for s in plan
                if s['executable'] == 'vehicle' and s['parameters']['index'] == index)
    vehicle = build(spec)
    subscription_callback(vehicle, '/plant/start_time')(Clock())
    if index > 0:
        subscription_callback(vehicle,
                              f'/vehicle_{index - 1}/model')(Float64MultiArray(data=[0.007, 0.4]))
    return vehicle, readings_period(vehicle, index, period_ns,
                                    delay_periods), lambda: vehicle.inputs.next_period


def relay_feed(plan, index, period_ns):
    spec = next(s for s in plan
                if s['executable'] == 'delay_relay' and s['namespace'] == f'/vehicle_{index}')
    relay = build(spec)
    return relay, relay_period(relay, index, period_ns), lambda: relay.stats.received


def probe_node(scenario, role, index, work):
    """
    Return the probe's node ``role`` (plant, vehicle, relay) of vehicle ``index``.

    graph_probe's design as bench_graph.py runs it, for more periods than the bench feeds.
    """
    config = probe_config(scenario, 10 ** 9)
    [node] = graph_probe._build_nodes(config, [(role, index)], work)
    node._ready_timer.cancel()  # started by hand: there is no subscriber to wait for
    return node


def probe_plant_feed(scenario, period_ns, work):
    plant = probe_node(scenario, 'plant', 0, work)
    callbacks = [
        subscription_callback(plant, f'/vehicle_{k}/control') for k in range(scenario.n_vehicles)
    ]
    plant.period = 0
    plant._publish_period()

    def period(n):
        return [(callback, _cdr.stamped_vector(n * period_ns, f'vehicle_{k}', 0.0))
                for k, callback in enumerate(callbacks)]
    return plant, period, lambda: plant.period


def probe_vehicle_feed(scenario, index, period_ns, work):
    vehicle = probe_node(scenario, 'vehicle', index, work)
    return vehicle, readings_period(vehicle, index, period_ns,
                                    scenario.delay_periods), lambda: vehicle._next


def probe_relay_feed(scenario, index, period_ns, work):
    relay = probe_node(scenario, 'relay', index, work)
    return relay, relay_period(relay, index, period_ns), lambda: relay._released + len(relay._held)


def check_progress(name, done, periods):
    """
    Raise unless the node worked through all ``periods``.

    Raise unless the node worked through all ``periods`` (``done()``: periods its plant stepped,
    its vehicle computed, its relay took in): a node stuck waiting would time nothing but its
    checks.
    """
    if done() != periods:
        raise RuntimeError(f'{name}: worked through {done()} of {periods} periods')


def feed(period, first, periods):
    """
    Deliver periods ``first`` ..

    ``first + periods - 1``: every ``(callback, message)`` of ``period(n)``, the messages
    serialized beforehand; returns the time it took (s).
    """
    calls = [call for n in range(first, first + periods) for call in period(n)]
    begin = time.perf_counter()
    for callback, message in calls:
        callback(message)
    return time.perf_counter() - begin


def time_per_period_us(period, start, periods, repeat):
    """
    Median over ``repeat`` runs of ``periods`` periods (us per period).

    The periods go on counting from ``start`` (after the warm-up) so that each is a new one.
    """
    return statistics.median(1e6 * feed(period, start + i * periods, periods) / periods
                             for i in range(repeat))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--periods', type=int, default=3000,
                        help='periods per timed run (default 3000)')
    parser.add_argument('--repeat', type=int, default=5, help='timed runs per node (default 5)')
    args = parser.parse_args(argv)
    runs = WARMUP_PERIODS + args.periods * args.repeat
    scenario = load(SCENARIO).with_duration((runs + 10) * load(SCENARIO).control_period_s)
    period_ns = int(round(scenario.control_period_s * 1e9))
    plan = [dataclasses.asdict(spec) for spec in node_plan(scenario, 'lockstep')]
    work = tempfile.mkdtemp(prefix='bench_node_work_')
    rows = (('plant', lambda: plant_feed(plan, scenario, period_ns),
             lambda: probe_plant_feed(scenario, period_ns, work)),
            ('plant, no scene', lambda: plant_feed(plan, scenario, period_ns, 0.0),
             None), ('plant, a scene each period',
                     lambda: plant_feed(plan, scenario, period_ns, scenario.control_period_s),
                     None), ('leader (vehicle 0)',
                             lambda: vehicle_feed(plan, 0, period_ns, scenario.delay_periods),
                             lambda: probe_vehicle_feed(scenario, 0, period_ns, work)),
            (f'follower (vehicle {FOLLOWER})',
             lambda: vehicle_feed(plan, FOLLOWER, period_ns, scenario.delay_periods),
             lambda: probe_vehicle_feed(scenario, FOLLOWER, period_ns, work)),
            (f'relay (link {FOLLOWER - 1} -> {FOLLOWER})',
             lambda: relay_feed(plan, FOLLOWER, period_ns),
             lambda: probe_relay_feed(scenario, FOLLOWER, period_ns, work)))
    results = {}
    try:
        with allocate_domain_id() as lease:
            rclpy.init(domain_id=lease.domain_id)
            try:
                for name, *builders in rows:
                    for side, builder in zip(('graph', 'probe'), builders):  # one node at a time
                        if builder is None:
                            continue  # a variant of the graph's node: no probe of its own
                        node, period, done = builder()
                        try:
                            feed(period, 0, WARMUP_PERIODS)
                            results[name, side] = time_per_period_us(period, WARMUP_PERIODS,
                                                                     args.periods, args.repeat)
                            check_progress(f'{side} {name}', done,
                                           WARMUP_PERIODS + args.periods * args.repeat)
                        finally:
                            node.destroy_node()
            finally:
                rclpy.try_shutdown()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    followers = scenario.n_vehicles - 1
    print(
        f'{SCENARIO}, lockstep, node callbacks called directly (no DDS delivery); us per period, '
        'median of '
        f'{args.repeat} runs of {args.periods} periods')
    print(f"{'node':<28} {'graph':>8} {'probe':>8} {'graph - probe':>14}")
    for name, *_ in rows:
        graph, probe = results[name, 'graph'], results.get((name, 'probe'))
        if probe is None:
            print(f'{name:<28} {graph:8.1f}')
            continue
        print(f'{name:<28} {graph:8.1f} {probe:8.1f} {graph - probe:14.1f}')
    plant, leader, follower, relay = (name for name, _, probe in rows if probe is not None)

    def string_total(side):
        return results[plant, side] + results[
            leader, side] + followers * (results[follower, side] + results[relay, side])
    graph, probe = string_total('graph'), string_total('probe')
    print(
        f"{f'{scenario.n_vehicles} vehicles':<28} {graph:8.1f} {probe:8.1f} {graph - probe:14.1f} "
        '  '
        f'(plant + leader + {followers} x (follower + relay))')


if __name__ == '__main__':
    main()
