"""
``platoon check -- COMMAND``: a user's vehicle node in the harness, judged by the protocol.

The nodes are test/cli/external_paper_node.py, correct or broken on purpose (its ``fault``
parameter, given through the command's own ``--ros-args``): each broken one must fail the rule it
breaks, with the reason, and leave no process behind. Runs are short (1 to 2 s of one scenario).
"""
import json
import sys
from test.cli.test_run_graph import PLATOON
from test.graph.test_external import PAPER_NODE
from test.machine import scaled

from platoon_ros.graph.launcher import processes_whose_command
import pytest

pytestmark = pytest.mark.slow

#: How long a check may take (s, wall, on the reference machine; test.machine scales it).
CHECK_TIMEOUT_S = 180.0
#: How long the harness waits for the external node to be ready (s, wall, reference machine): the
#: node's process and its discovery of the graph take longer on a slow or loaded machine.
READY_TIMEOUT_S = 30.0


def platoon_check(process_group, tmp_path, *options, fault=''):
    """``platoon check OPTIONS -- python external_paper_node.py``; returns (exit status, JSON)."""
    node = [sys.executable, str(PAPER_NODE)]
    if fault:
        node += ['--ros-args', '-p', f'fault:={fault}']
    out = tmp_path / 'check'
    child = process_group.start('check', PLATOON + ['check', '--out', str(out), *options,
                                                    '--', *node])
    status = child.wait(scaled(CHECK_TIMEOUT_S))
    assert (out / 'check.json').exists(), child.output_tail(40)
    # this check's node: its parameter file is under --out (another test's node is not an orphan)
    orphans = processes_whose_command(lambda args: str(PAPER_NODE) in ' '.join(args)
                                      and str(out) in ' '.join(args))
    assert not orphans, 'orphans left'
    return status, json.loads((out / 'check.json').read_text()), child


def test_a_node_that_keeps_the_contract_passes_and_is_compared_with_the_paper(
        process_group, tmp_path):
    status, report, child = platoon_check(process_group, tmp_path, '--scenarios', 'loss_bursts',
                                          '--duration', '1',
                                          '--timeout', f'{scaled(READY_TIMEOUT_S):.0f}')
    assert status == 0, child.output_tail(40)
    entry, = report['scenarios']
    assert entry['passed'] and all(check['passed'] for check in entry['checks'])
    assert 'decided without their sample' in {c['rule']: c for c in entry['checks']}[
        'missing_samples']['reason'], 'the bursts must exercise the watermarks'
    assert [row['law'] for row in entry['performance']] == ['external', 'paper']
    assert entry['latency_s']['periods'] == 100
    assert (tmp_path / 'check' / 'spacing_errors.png').exists()
    assert 'protocol: every check passed' in child.stdout()


@pytest.mark.parametrize('fault, rule, words', [
    ('skip_every_10th', 'answered_every_period', 'no control for period 9 (t = 0.09 s)'),
    ('own_clock', 'stamps_on_grid', 'never with the own clock'),
    ('publish_nan', 'finite_controls', 'non-finite control for period 50'),
    ('never_ready', 'ready', 'said on /platoon/ready'),
    ('linger', 'after_end', 'still running after the run ended'),
])
def test_a_broken_node_fails_the_rule_it_breaks_with_the_reason(
        process_group, tmp_path, fault, rule, words):
    # A node that never says it is ready is waited for 8 s; the others get a loaded machine's time.
    timeout_s = '8' if fault == 'never_ready' else f'{scaled(2 * READY_TIMEOUT_S):.0f}'
    status, report, child = platoon_check(process_group, tmp_path, '--scenarios', 'constant_delay',
                                          '--duration', '1', '--timeout', timeout_s, fault=fault)
    assert status == 1, child.output_tail(40)
    checks = {c['rule']: c for c in report['scenarios'][0]['checks']}
    assert not checks[rule]['passed'] and words in checks[rule]['reason'], checks[rule]
    assert f'{rule}: ' in child.stdout() and 'protocol: FAILED in constant_delay' in child.stdout()
