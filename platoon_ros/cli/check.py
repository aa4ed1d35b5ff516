"""
``platoon check -- COMMAND...``: your vehicle node against the contract and the paper's law.

COMMAND starts your node (``ros2 run my_pkg my_node``, ``python my_node.py``); ``platoon check``
appends the ``--ros-args`` of each run (docs/controller_contract.md) and starts it as follower
``--vehicle`` of a short platoon, once per harness scenario: a constant delay, jitter, bursts of
loss, an outage, theta = 0 and 0.2 s, a leader manoeuvre (``--scenarios``). Each run is lockstep
through the ROS graph (every other node in one process) and is judged by the protocol rules of the
contract: answered every period, stamps on the grid and of the
right period, one control per period, no non-finite control, periods decided when a sample is
missing at its watermark, nothing after the run's end; the latency from readings to control is
reported per period. Then the performance of your node beside the paper's law on the same
scenario (offline, the lockstep graph's oracle): spacing error RMS and peak, string gains,
collisions, saturation (the metrics of ``platoon compare``). ``--out`` gets check.md, check.json
and the plots. Exit status 0 only if every protocol check of every scenario passes, 1 if one fails
(the exit status table below).
"""
import argparse
from pathlib import Path
import re

import numpy as np
from platoon_ros.cli.common import add_subcommand, CliError, write_json
from platoon_ros.cli.outputs import check_output, DIRECTORY, replaced
from platoon_ros.core.protocol import judge_run, latency_s, RULES
from platoon_ros.core.scenario import read_raw, scenario_from_dict
from platoon_ros.core.simulator import simulate_sampled
from platoon_ros.graph import GraphError, run as run_through_graph
from platoon_ros.graph.compare import combination_metrics, law_spacing_errors, markdown_table
from platoon_ros.graph.exit_status import ExitStatus, help_epilog
from platoon_ros.graph.external import External
from platoon_ros.graph.scenarios import resolve_scenario
import yaml

#: The scenario every harness scenario starts from, and what each changes.
BASE = 'compare_base'
BASE_CHANGES = {'vehicles': {'count': 4}}
#: Harness scenario -> (what it exercises, its changes to the base).
HARNESS = {
    'no_delay': ('theta = 0 s, links without delay, leader sinusoid', {'theta_s': 0.0}),
    'constant_delay': ('theta = 0.2 s, every link delays 0.2 s, leader sinusoid',
                       {'theta_s': 0.2, 'links': {'delay_s': 0.2}}),
    'jitter': ('theta = 0.2 s, delays uniform in [0, 0.2] s, leader sinusoid',
               {'theta_s': 0.2,
                'links': {'delay_model': 'uniform', 'delay_s': 0.2, 'jitter_s': 0.2}}),
    'loss_bursts': ('theta = 0.2 s, bursts of loss (Gilbert-Elliott, mean burst 5), sinusoid',
                    {'theta_s': 0.2, 'links': {'delay_s': 0.2, 'ge_p_good_to_bad': 0.1,
                                               'ge_p_bad_to_good': 0.2}}),
    'outage': ('theta = 0.2 s, every link down from 1 s to 2 s, leader sinusoid',
               {'theta_s': 0.2, 'links': {'delay_s': 0.2, 'outages_s': [[1.0, 2.0]]}}),
    'leader_brake': ('theta = 0.2 s, the leader brakes hard at 1 s',
                     {'theta_s': 0.2, 'links': {'delay_s': 0.2}, 'leader': 'brake'}),
}
#: What the plant of a check waits for a control before it ends the run (s, wall).
LOCKSTEP_TIMEOUT_S = 3.0


def add_parser(subparsers):
    p = add_subcommand(subparsers, 'check', 'check a vehicle node of yours against the contract',
                       __doc__)
    p.add_argument('--vehicle', type=int, default=2, metavar='K',
                   help='the follower your node drives, 1..3 (default %(default)s)')
    p.add_argument('--scenarios', default=','.join(HARNESS), metavar='NAMES',
                   help=f'comma-separated harness scenarios (default all: {",".join(HARNESS)})')
    p.add_argument('--duration', type=float, default=3.0, metavar='S',
                   help='length of each run (s, default %(default)g)')
    p.add_argument('--timeout', type=float, default=30.0, metavar='S',
                   help='how long to wait for your node to be ready (s, wall; '
                        'default %(default)g)')
    p.add_argument('--out', default='check_out', metavar='DIR',
                   help='directory for check.md, check.json, the plots and the runs '
                        '(default %(default)s)')
    p.add_argument('command', nargs=argparse.REMAINDER,
                   help='after --: the command that starts your node')
    p.epilog = help_epilog('check')
    p.set_defaults(run=run)
    return p


def harness_scenarios(names, duration_s):
    """Build the harness scenarios ``names``: ``[(name, description, Scenario, YAML)]``."""
    unknown = [name for name in names if name not in HARNESS]
    if unknown or not names:
        raise CliError(f'--scenarios: expected some of {list(HARNESS)}, got {names}')
    path = resolve_scenario(BASE)
    raw = read_raw(path)
    scenarios = []
    for name in names:
        description, changes = HARNESS[name]
        one = {**raw, **BASE_CHANGES, 'name': f'check_{name}', 'duration_s': duration_s}
        one['vehicles'] = {**raw['vehicles'], **BASE_CHANGES['vehicles']}
        for field, value in changes.items():
            if field == 'leader':
                one['leader'] = raw['manoeuvres'][value]
            elif field == 'links':
                one['links'] = dict(value)
            else:
                one[field] = value
        if 'leader' not in changes:
            one['leader'] = raw['manoeuvres']['sinusoid']
        one['leader'] = {**one['leader']}
        if one['leader']['profile'] == 'brake':
            one['leader']['brake_at_s'] = 1.0
        one.pop('manoeuvres', None)
        scenarios.append((name, description, scenario_from_dict(one, source=f'{BASE} ({name})'),
                          yaml.safe_dump(one, sort_keys=False)))
    return scenarios


def check_one(name, scenario, text, command, k, out, timeout_s):
    """Run the node in one harness scenario; return the report's entry and the result (or None)."""
    external = External({k: command}, timeout_s,
                        plant_parameters={'lockstep_timeout_s': LOCKSTEP_TIMEOUT_S})
    outcome, result, log = '', None, ''
    try:
        result = run_through_graph(scenario, 'lockstep', layout='composed',
                                   run_dir=out / 'runs' / name, scenario_text=text,
                                   external=external).sim_result
    except GraphError as err:
        outcome = _first_lines(str(err))
        if 'exited early' in outcome:  # the node's last words: what the first line cannot say
            log = str(err).strip().partition('\n')[2]
    checks = judge_run(external.observation(k, outcome))
    latency = np.asarray(latency_s(external.observation(k, outcome)))
    entry = {'scenario': name, 'passed': all(c.passed for c in checks),
             'checks': [c._asdict() for c in checks], 'outcome': outcome, 'log_tail': log,
             'latency_s': {'periods': int(latency.size),
                           **({key: float(f(latency)) for key, f in (
                               ('p50', np.median), ('p99', lambda x: np.percentile(x, 99)),
                               ('max', np.max))} if latency.size else {})}}
    return entry, result


def _first_lines(text):
    """
    Say what ended a run, from its error.

    The plant's verdict (``STALLED: ...``, ``PROTOCOL: ...``) if the log tail has one, else the
    error's first line.
    """
    verdict = re.search(r'\b(?:STALLED|PROTOCOL|COLLISION): .*', text)
    first = text.strip().splitlines()[0] if text.strip() else 'the run failed'
    return f'{first.rstrip(":")}: {verdict.group(0)}' if verdict else first


def run(args):
    check_output('--out', args.out, DIRECTORY)
    command = args.command[1:] if args.command[:1] == ['--'] else args.command
    if not command:
        raise CliError('expected the command that starts your node after --, e.g. '
                       '`platoon check -- ros2 run my_pkg my_node`')
    names = [name.strip() for name in args.scenarios.split(',') if name.strip()]
    scenarios = harness_scenarios(names, args.duration)
    k = args.vehicle
    n = scenarios[0][2].n_vehicles
    if not 1 <= k < n:
        raise CliError(f'--vehicle {k}: expected a follower, 1..{n - 1}')
    out = Path(args.out)
    replaced(out / 'runs')
    entries, rows, results, labels = [], [], [], []
    for name, description, scenario, text in scenarios:
        entry, result = check_one(name, scenario, text, command, k, out, args.timeout)
        entry['description'] = description
        entries.append(entry)
        print(f'{name}: {"PASS" if entry["passed"] else "FAIL"}', flush=True)
        for check in entry['checks']:
            if not check['passed']:
                print(f'  {check["rule"]}: {check["reason"]}')
        if entry['log_tail']:
            print('  last lines of its log:\n' + '\n'.join(
                f'    {line}' for line in entry['log_tail'].splitlines()))
        if result is None:
            continue
        paper = simulate_sampled(scenario)
        for law, res in (('external', result), ('paper', paper)):
            whose = 'yours' if law == 'external' else 'built-in'
            row = {**combination_metrics(scenario, res), 'law': law,
                   'runner': f'{name}, {whose} as vehicle {k}'}
            rows.append(row)
            results.append((scenario, res))
            labels.append(f'{name}: {"yours" if law == "external" else "paper"}')
        entry['performance'] = rows[-2:]
    passed = all(entry['passed'] for entry in entries)
    report = protocol_markdown(entries, command, k) + '\n\n' + performance_markdown(rows)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'check.md').write_text(report + '\n')
    write_json(out / 'check.json', {'command': command, 'vehicle': k, 'passed': passed,
                                    'rules': RULES, 'scenarios': entries})
    print(f'report: {out / "check.md"}\njson: {out / "check.json"}')
    if rows:
        from platoon_ros.report.plots import plot_comparison_errors, plot_string_gains
        title = f"platoon check: your node as vehicle {k} beside the paper's law"
        errors = [law_spacing_errors(sc, res) for sc, res in results]
        for path in (plot_comparison_errors([res.t for _, res in results], errors, labels,
                                            out / 'spacing_errors.png', title),
                     plot_string_gains(rows, labels, out / 'string_gains.png', title)):
            print(f'plot: {path}')
    failed = [entry['scenario'] for entry in entries if not entry['passed']]
    print(f'protocol: {"every check passed" if passed else "FAILED in " + ", ".join(failed)}')
    return ExitStatus.OK if passed else ExitStatus.CHECK_FAILED


def protocol_markdown(entries, command, k):
    """Write the protocol table: one row per scenario, each rule's verdict, the latency."""
    lines = [f'# platoon check: `{" ".join(command)}` as vehicle {k}', '',
             '| scenario | result | ' + ' | '.join(RULES) + ' | latency p50 / p99 / max (ms) |',
             '|---|---|' + '---|' * len(RULES) + '---|']
    for entry in entries:
        verdicts = ' | '.join('pass' if c['passed'] else 'FAIL' for c in entry['checks'])
        latency = entry['latency_s']
        ms = ' / '.join(f'{latency[key] * 1e3:.2f}' for key in ('p50', 'p99', 'max')) \
            if 'max' in latency else '-'
        result = 'PASS' if entry['passed'] else 'FAIL'
        lines.append(f'| {entry["scenario"]} | {result} | {verdicts} | {ms} |')
    lines += ['', '## Reasons', '']
    for entry in entries:
        lines.append(f'- **{entry["scenario"]}** ({entry["description"]}):')
        lines += [f'  - {c["rule"]}: {"pass" if c["passed"] else "FAIL"}: {c["reason"]}'
                  for c in entry['checks']]
    return '\n'.join(lines)


def performance_markdown(rows):
    """Write the performance table (platoon compare's): your node's runs beside the paper's."""
    if not rows:
        return '## Performance\n\nNo run completed.'
    return ("## Performance beside the paper's law\n\nSpacing errors are the paper's: the "
            "regulated gap minus the potential's minimum, for every follower.\n\n"
            + markdown_table(rows))
