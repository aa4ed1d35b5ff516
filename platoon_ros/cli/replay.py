"""
``platoon replay BAG --vehicle K``: run a recorded vehicle's controller again and check it.

Starts the real vehicle node of vehicle K (0 = the leader) with the parameters the recorded run
gave it, rebuilt from the scenario recorded in the bag (``--param NAME=VALUE`` changes one, e.g. to
try another gain), feeds it the inputs it received in the run (its readings, its predecessor's
controls, the start time, its predecessor's model) as they were recorded, and compares each control
it computes with the recorded one. The replay runs on a ROS domain of its own, without the plant or
the other vehicles; it takes a few seconds.

Exit status: 0 if every control is within ``--tolerance`` of the recorded one; 1 if one differs by
more, or if the bag lacks periods the vehicle computed in the run (a truncated bag is replayed as
far as it goes, and fails); 2 for bad input (no bag, a bag without the topics needed, a bad vehicle
index or parameter).

A lockstep recording replays exactly. A realtime recording replays exactly where the vehicle had
its predecessor's control in time; where it held the last one, the replay differs.
"""
import signal
import sys
import tempfile

from platoon_ros.cli.common import add_subcommand, CliError
from platoon_ros.core.lane import periods_in_lane
from platoon_ros.graph.domains import allocate_domain_id
from platoon_ros.graph.plan import node_plan
from platoon_ros.graph.recorded import (decoded, open_bag, recorded_mode, recorded_scenario,
                                        require_topics, run_periods, start_time_ns)
from platoon_ros.graph.replay import input_feed, input_topics, VehicleReplay
from platoon_ros.nodes import interfaces as ifc
import yaml

#: Default largest accepted |replayed - recorded| control (m/s^2).
DEFAULT_TOLERANCE_MPS2 = 1e-9


def add_parser(subparsers):
    """Add the ``replay`` subcommand to a ``platoon`` argparse subparsers object."""
    p = add_subcommand(subparsers, 'replay',
                       "replay a vehicle's recorded inputs into the real node, compare its "
                       'controls', __doc__)
    p.add_argument('bag', help='bag of a recorded run (platoon run --record)')
    p.add_argument('--vehicle', type=int, required=True, metavar='K',
                   help='vehicle index, 0 = leader')
    p.add_argument(
        '--tolerance', type=float, default=DEFAULT_TOLERANCE_MPS2, metavar='U',
        help=f'largest accepted control difference (m/s^2, default {DEFAULT_TOLERANCE_MPS2:g})')
    p.add_argument('--param', action='append', default=[], metavar='NAME=VALUE',
                   help='override a parameter of the vehicle node (repeatable), e.g. beta=120')
    p.set_defaults(run=run)
    return p


def parse_params(entries, parameters):
    """
    ``['beta=120']`` -> ``{'beta': 120.0}``.

    Each VALUE read as YAML, an integer given for a parameter the plan holds as a float made a
    float (ROS parameters are typed).

    :param parameters: the node's planned parameters.
    :raises CliError: for an entry that is not NAME=VALUE, or whose NAME is not one of the planned
        parameters (a typo would otherwise replay the recorded controller and pass).
    """
    overrides = {}
    for entry in entries:
        name, sep, text = entry.partition('=')
        if not sep or not name or not text:
            raise CliError(f'--param {entry!r}: expected NAME=VALUE, e.g. beta=120')
        if name not in parameters:
            raise CliError(
                f'--param {entry!r}: the vehicle has no parameter {name!r}; expected one of '
                f'{", ".join(sorted(parameters))}')
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise CliError(
                f'--param {entry!r}: VALUE is not a YAML scalar or list ({exc})') from None
        if isinstance(parameters.get(name), float) and isinstance(
                value, int) and not isinstance(value, bool):
            value = float(value)
        overrides[name] = value
    return overrides


def _interrupt(signum, frame):
    raise KeyboardInterrupt(signal.Signals(signum).name)


def run(args):
    """
    Publish ``feed`` with flow control, then wait for the control of ``last_period``.

    Replay; return 0 if every control is within the tolerance, 1 if not.
    """
    if not args.tolerance >= 0.0:
        raise CliError(f'--tolerance must be >= 0 m/s^2, got {args.tolerance}')
    bag = open_bag(args.bag)
    for recovery in bag.recoveries:
        print(f'platoon replay: warning: {recovery}; replaying what was recovered',
              file=sys.stderr)
    scenario = recorded_scenario(bag)
    k = args.vehicle
    if not 0 <= k < scenario.n_vehicles:
        raise CliError(
            f'--vehicle {k}: the recorded run {scenario.name} has vehicles '
            f'0..{scenario.n_vehicles - 1}'
        )
    control_topic = f'{ifc.vehicle_namespace(k)}/{ifc.CONTROL}'
    inputs = input_topics(k)
    require_topics(bag, [ifc.SCENARIO, control_topic] + inputs, f'replaying vehicle {k}')
    t0_ns = start_time_ns(bag)
    period_ns = ifc.seconds_to_ns(scenario.control_period_s)
    spec = next(s for s in node_plan(scenario, 'lockstep')
                if s.executable == 'vehicle' and s.namespace == ifc.vehicle_namespace(k))
    overrides = parse_params(args.param, spec.parameters)
    spec.parameters.update(overrides)

    recorded = {ifc.stamp_ns(msg.header.stamp): msg.accel.linear.x
                for _, msg in decoded(bag, [control_topic])[control_topic]}
    periods = run_periods(bag, scenario)
    due = periods_in_lane(scenario.n_vehicles, scenario.outside, scenario.events, periods)[k]
    feed, last_period, missing = input_feed(bag, k, t0_ns, period_ns, scenario.delay_periods)
    expected = sorted(s for s in recorded if (s - t0_ns) // period_ns <= last_period)
    if not expected:
        raise CliError(
            f'{bag.path}: no period of vehicle {k} has both its control and its inputs recorded '
            f'({missing})')
    skipped = len(recorded) - len(expected)
    if skipped:
        print(
            f'platoon replay: warning: {skipped} recorded controls after period {last_period} not '
            'compared: '
            f'{missing}', file=sys.stderr)
    print(
        f'replaying vehicle {k} of {scenario.name} from {bag.path}: {len(feed)} input messages, '
        f'{len(expected)} controls to compare' +
        (f', overriding {overrides}' if overrides else ''), flush=True)
    signal.signal(signal.SIGTERM, _interrupt)  # SIGTERM stops the vehicle node as Ctrl-C does
    with allocate_domain_id() as lease, tempfile.TemporaryDirectory(
            prefix='platoon_replay_') as run_dir:
        topics = {topic: bag.topics[topic] for topic in inputs}
        with VehicleReplay(spec, topics, lease.domain_id, run_dir, t0_ns, period_ns) as replay:
            stalled = replay.run(feed, (expected[-1] - t0_ns) // period_ns)
    return _compare(recorded, replay.controls, expected, t0_ns, period_ns, args.tolerance, stalled,
                    (due, f'vehicle {k} computed in the run ({periods} periods); {missing}'),
                    recorded_mode(bag))


def _compare(recorded, replayed, expected, t0_ns, period_ns, tolerance, stalled, due, mode):
    """
    Print the largest difference and return the exit status.

    0 if every control of the run was compared and within ``tolerance``, else 1. Stamps are
    printed in run time (s from period 0, ``t0_ns``).

    :param due: ``(count, what)``: how many controls the vehicle computed in the run, and a phrase
        saying whose and what the bag lacks.
    :param mode: the recorded run's mode (platoon_ros.graph.recorded.recorded_mode): a realtime
        run's differences get their likely reason.
    """
    missing = [s for s in expected if s not in replayed]
    compared = [s for s in expected if s in replayed]
    incomplete = len(compared) < due[0]
    if stalled:
        print(f'platoon replay: {stalled}', file=sys.stderr)
    largest = 0.0
    if compared:
        worst = max(compared, key=lambda s: abs(replayed[s] - recorded[s]))
        largest = abs(replayed[worst] - recorded[worst])
        n = (worst - t0_ns) // period_ns
        print(
            f'{len(compared)} controls compared: largest |replayed - recorded| = {largest:.3g} '
            'm/s^2 at '
            f't = {(worst - t0_ns) * 1e-9:.3f} s (period {n}): recorded {recorded[worst]!r}, '
            'replayed '
            f'{replayed[worst]!r}'
        )
    if missing:
        print(
            f'{len(missing)} recorded controls were not replayed (the first at t = '
            f'{(missing[0] - t0_ns) * 1e-9:.3f} s)'
        )
    if incomplete:
        print(f'the bag is incomplete: {len(compared)} of the {due[0]} controls {due[1]}')
    ok = bool(compared) and not missing and not incomplete and largest <= tolerance
    print(f'{"PASS" if ok else "FAIL"}: tolerance {tolerance:g} m/s^2')
    if not ok and mode == 'realtime' and largest > tolerance:
        print("(a realtime recording: where the vehicle held its predecessor's last control, "
              'drove autonomously or read a reading late, the replay, which gives it every input '
              "on time, differs; the run's health line says where it degraded. A lockstep "
              'recording replays exactly.)')
    return 0 if ok else 1
