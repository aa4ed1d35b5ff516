"""
``platoon report BAG``: the metrics of a recorded run, from its bag alone.

From the scenario, the ground truth, every vehicle's control and predecessor control, and the
/diagnostics recorded in the bag:

- the summary of ``platoon sim``, computed the same way (a lockstep run's bag gives the numbers
  of ``platoon sim``);
- per follower: spacing error (regulated gap minus the equilibrium gap) RMS and max, relative
  speed and local control RMS and max, the string-stability gains against the predecessor and the
  head-to-tail ratio, Lyapunov-bound violations;
- per link (the relay into follower k): the relay's counts (received, delivered, dropped, late,
  held) and achieved delays, and how many of the controls its predecessors sent arrived;
- message counts per topic.

``--json FILE`` writes all of it (the summary keys at the top level, as ``platoon sim --json``);
``--plots DIR`` writes the paper-style PNG plots and an ``index.html`` that shows them with the
numbers; a lockstep run with the own-sensor check on also gets its residual plot, each follower's
check replayed from the bag (its recorded readings and predecessor controls). A truncated bag (a
recorder that was killed) is reported as far as it was recovered, and the report says so; a bag
that is not one, or lacks the scenario or the ground truth, is an error (exit status 2).
"""
import sys

import numpy as np
from platoon_ros.cli.common import (add_subcommand, CliError, format_health, format_summary,
                                    write_json)
from platoon_ros.cli.outputs import check_outputs, DIRECTORY, FILE
from platoon_ros.cli.progress import add_quiet_option, progress
from platoon_ros.core.delay import LINK_COUNTS, LINK_DELAYS, parse_link_status
from platoon_ros.core.health import run_health
from platoon_ros.core.lane import predecessor_at, predecessor_schedules
from platoon_ros.core.link import used_in_run
from platoon_ros.core.metrics import follower_metrics, string_stable, STRING_STABLE_GAIN, summary
from platoon_ros.core.pacing import pace_verdict
from platoon_ros.core.simulator import result_from_truth
from platoon_ros.graph.recorded import (decoded, ground_truth, last_statuses, open_bag,
                                        recorded_mode, recorded_scenario, replayed_residuals,
                                        require_topics, residual_topics, start_time_ns,
                                        status_values)
from platoon_ros.nodes import interfaces as ifc


def add_parser(subparsers):
    """Add the ``report`` subcommand to a ``platoon`` argparse subparsers object."""
    p = add_subcommand(subparsers, 'report', 'metrics, plots and an HTML page of a recorded run',
                       __doc__)
    p.add_argument('bag', help='bag of a recorded run (platoon run --record)')
    p.add_argument('--json', metavar='FILE', help='write the report as JSON')
    p.add_argument('--plots', metavar='DIR', help='write PNG plots and index.html into DIR')
    add_quiet_option(p)
    p.set_defaults(run=run)
    return p


def run(args):
    """Report on the bag; return 0 (bad input raises CliError)."""
    check_outputs(('--json', args.json, FILE), ('--plots', args.plots, DIRECTORY))
    with progress(args, unit='messages', desc='reading the bag') as bar:
        report, result, scenario = build_report(args.bag, None if bar.disable else bar)
    for warning in report['warnings']:
        print(f'platoon report: warning: {warning}', file=sys.stderr)
    print(format_report(report))
    if args.json:
        print(f'report: {write_json(args.json, report)}')
    if args.plots:
        from platoon_ros.report.html import write_index
        from platoon_ros.report.plots import plot_run
        images = plot_run(result, scenario, args.plots)
        for path in images:
            print(f'plot: {path}')
        print(f'html: {write_index(report, images, args.plots)}')
    return 0


def build_report(path, bar=None):
    """
    Return the report of the bag at ``path``: ``(report dict, SimResult, Scenario)``.

    :param bar: a progress bar to count the messages read on, or None.

    :raises CliError: naming the bag and the topic or field, for anything that is not the bag of a
        recorded run.
    """
    bag = open_bag(path)
    warnings = [f'{recovery}; the report covers what was recovered' for recovery in bag.recoveries]
    scenario = recorded_scenario(bag)
    n = scenario.n_vehicles
    control_topics = [f'{ifc.vehicle_namespace(k)}/{ifc.CONTROL}' for k in range(n)]
    predecessor_topics = [
        f'{ifc.vehicle_namespace(k)}/{ifc.PREDECESSOR_CONTROL}' for k in range(1, n)
    ]
    require_topics(bag, [ifc.SCENARIO, ifc.START_TIME, ifc.GROUND_TRUTH] + control_topics,
                   'a report')
    t0_ns = start_time_ns(bag)
    period_ns = ifc.seconds_to_ns(scenario.control_period_s)
    topics = [ifc.GROUND_TRUTH, ifc.DIAGNOSTICS] + control_topics + predecessor_topics
    mode = recorded_mode(bag)
    replay = scenario.options.detector and mode == 'lockstep'
    if replay:
        topics += [topic for topic in residual_topics(scenario) if topic not in topics]
    messages = decoded(bag, topics, bar)
    truth = ground_truth(bag, messages[ifc.GROUND_TRUTH], scenario, t0_ns, period_ns)
    warnings += truth.warnings
    controls = [_controls(messages[topic]) for topic in control_topics]
    result = result_from_truth(scenario, truth.t, truth.y, truth.v, truth.u, mode=f'graph-{mode}')
    if replay:
        residuals, detections, problem = replayed_residuals(scenario, messages, t0_ns, period_ns,
                                                            len(truth.t))
        if problem is None:
            result.extra.update(residuals=residuals, detections=detections)
        else:
            warnings.append(f'no residual plot: {problem}')
    diagnostics = last_statuses(messages[ifc.DIAGNOSTICS])
    if not diagnostics:
        warnings.append(f'no {ifc.DIAGNOSTICS} recorded: relay delays and drops are unknown')
    # the final status has them
    elif 'periods' not in (diagnostics.get('platoon/plant') or {}).get('values', {}):
        warnings.append(
            'the run did not end in this bag (no final platoon/plant status: interrupted?): it '
            'holds '
            f"{truth.t[-1]:g} s of the scenario's {scenario.duration_s:g} s")
    report = summary(scenario, result)
    if mode == 'realtime':  # as platoon run says it, from the same statuses
        statuses = status_values(messages[ifc.DIAGNOSTICS])
        health = run_health(statuses, scenario.n_vehicles)
        report['health'] = {**health.as_dict(), 'line': format_health(health)}
        verdict = pace_verdict(statuses, scenario.control_period_s)
        if verdict is not None:
            report['pace'] = {**verdict.as_dict(), 'line': verdict.line()}
    end = (t0_ns + ifc.seconds_to_ns(float(truth.t[-1])), ifc.seconds_to_ns(scenario.theta_s))
    report.update({
        'bag': str(bag.path),
        'complete': not warnings,
        'warnings': warnings,
        'followers': follower_metrics(result, scenario),
        'links': [_link(bag, sent, _controls(messages[predecessor_topics[k - 1]]), diagnostics, k,
                        t0_ns, end)
                  for k, sent in _sent_to_followers(scenario, controls, t0_ns, period_ns).items()],
        'plant_status': diagnostics.get('platoon/plant'),
        'topics': {name: {'type': info.type, 'messages': info.message_count}
                   for name, info in sorted(bag.topics.items())},
        'messages': bag.message_count,
    })
    return report, result, scenario


def _controls(messages):
    """
    ``{stamp (ns): accel.linear.x (m/s^2)}`` of decoded AccelStamped ``messages``.

    The relays' watermarks left out.
    """
    return {ifc.stamp_ns(msg.header.stamp): msg.accel.linear.x for _, msg in messages
            if msg.header.frame_id != ifc.WATERMARK_FRAME}


def _sent_to_followers(scenario, controls, t0_ns, period_ns):
    """
    Per follower k, ``{stamp (ns): u}`` of the controls its lane predecessor sent it.

    For each period, those of the vehicle it followed then
    (platoon_ros.core.lane.predecessor_schedules).
    """
    sent = {}
    for k, schedule in sorted(
            predecessor_schedules(scenario.n_vehicles, scenario.outside, scenario.events).items()):
        sent[k] = {
            stamp: u
            for j in {p
                      for _, p in schedule if p >= 0}
            for stamp, u in controls[j].items()
            if predecessor_at(schedule, (stamp - t0_ns) // period_ns) == j
        }
    return sent


def _link(bag, sent, received, diagnostics, k, t0_ns, end):
    """
    Link k-1 -> k (the relay into follower k).

    The counts and delays of the relay's last status (platoon_ros.core.delay.parse_link_status;
    None without one), and of the controls follower k's predecessors ``sent`` it those it
    ``received`` (each ``{stamp: u}``); of those not received, how many follower k would have used
    during the run (platoon_ros.core.link.used_in_run with ``end`` = (the last sample's stamp,
    theta), both ns): the others were still on their way. ``status_stamp_s``: the status's stamp
    in run time (s from period 0, ``t0_ns``; a realtime relay stamps with the wall clock).
    """
    name = f'link_{k - 1}_{k}'
    status = diagnostics.get(f'platoon/{name}')
    numbers = dict.fromkeys(LINK_COUNTS + LINK_DELAYS)
    if status is not None:
        try:
            parsed = parse_link_status(status['values'])
        except ValueError as err:
            raise CliError(f'{bag.path}: {ifc.DIAGNOSTICS}: platoon/{name}: {err}') from None
        numbers.update({**parsed.counts, **parsed.delays_s})
    link = {
        'link': name,
        'controls_sent': len(sent),
        'controls_received': len(received),
        'controls_not_received': len(sent.keys() - received.keys()),
        'controls_missing': sum(1 for stamp in sent.keys() - received.keys()
                                if used_in_run(stamp, end[1], end[0])),
        'controls_altered': sum(1 for stamp, u in received.items() if sent.get(stamp) != u),
        'status_stamp_s': None if status is None else status['stamp_s'] - t0_ns * 1e-9,
        'status_level': None if status is None else status['level'],
    }
    link.update(numbers)
    return link


def format_report(report):
    """
    Return the report as text.

    The summary of ``platoon sim``, then followers, links and topics.
    """
    followers = report['followers']
    count = len(followers['spacing_error_rms_m'])
    columns = [  # (header, values of followers 1..n, decimals); string gains start at follower 2
        ('e rms (m)', followers['spacing_error_rms_m'], 4),
        ('e max (m)', followers['spacing_error_max_m'], 4),
        ('z_v rms', followers['rel_speed_rms_mps'], 4),
        ('z_v max', followers['rel_speed_max_mps'], 4),
        ('u^l rms', followers['local_control_rms_mps2'], 3),
        ('u^l max', followers['local_control_max_mps2'], 3),
        ('gain L2', [float('nan')] + followers['string_gain_l2'], 4),
        ('gain peak', [float('nan')] + followers['string_gain_peak'], 4),
        ('Lyapunov', followers['lyapunov_bound_violations'], 0),
    ]
    lines = [
        format_summary(report), *([report['pace']['line']] if 'pace' in report else []),
        *([report['health']['line']] if 'health' in report else []), '',
        'follower  ' + '  '.join(header for header, _, _ in columns) + '  (z_v m/s, u^l m/s^2)'
    ]
    for i in range(count):
        lines.append(f'{i + 1:8d}  ' + '  '.join(
            _cell(values[i], len(header), decimals) for header, values, decimals in columns))
    lines.append(f'head-to-tail ratio   L2 {followers["head_to_tail_l2"]:.4f}, '
                 f'peak {followers["head_to_tail_peak"]:.4f}')
    for key, norm in (('string_gain_l2', 'L2'), ('string_gain_peak', 'peak')):
        above = [f'{k} ({g:.4f})' for k, g in enumerate(followers[key], start=2)
                 if np.isfinite(g) and not string_stable(g)]
        lines.append(f'string gains ({norm}): ' + (
            f'NOT string stable: above {STRING_STABLE_GAIN:g} at followers {", ".join(above)}'
            if above else f'string stable (every known gain at most {STRING_STABLE_GAIN:g})'))
    violations = followers['lyapunov_bound_violations']
    if sum(violations):
        last = max(t for t in followers['lyapunov_last_violation_s'] if t is not None)
        lines.append(f'Lyapunov-bound violations: {sum(violations)} samples, '
                     f'{sum(followers["lyapunov_violations_in_history"])} of them in t < theta, '
                     f'the last at {last:g} s (the bound is that of the continuous-time, '
                     f'delay-free loop; the HTML page that --plots DIR writes explains it)')
    for link in report['links']:
        relay = (
            'no relay status recorded' if link['status_stamp_s'] is None else
            f'relay at {link["status_stamp_s"]:.2f} s: {link["delivered"]} delivered, '
            f'{link["dropped"]} dropped, '
            f'{link["late"]} late, delay mean {_ms(link["delay_mean_s"])} p99 '
            f'{_ms(link["delay_p99_s"])} '
            f'max {_ms(link["delay_max_s"])} ms')
        lines.append(f'{link["link"]}: {arrivals(link)}; {relay}')
    lines.append(
        f'bag {report["bag"]}: {report["messages"]} messages on {len(report["topics"])} topics' +
        ('' if report['complete'] else ' (INCOMPLETE, see the warnings)'))
    return '\n'.join(lines)


def arrivals(link):
    """Say what became of the controls sent over a link of the report, in one phrase."""
    pending = link['controls_not_received'] - link['controls_missing']
    return (f'{link["controls_received"]} of {link["controls_sent"]} controls arrived '
            f'({pending} still on their way at the end, {link["controls_missing"]} lost or late), '
            f'{link["controls_altered"]} altered')


def _cell(value, width, decimals):
    """
    Return ``value`` in a column ``width`` characters wide with ``decimals`` decimals.

    In exponent notation when it would not fit (a diverged run's 1e13), so the columns stay.
    """
    text = f'{value:{width}.{decimals}f}'
    return text if len(text) <= width else f'{value:{width}.{max(width - 7, 1)}e}'


def _ms(seconds):
    return 'nan' if seconds is None or not np.isfinite(seconds) else f'{seconds * 1e3:.1f}'
