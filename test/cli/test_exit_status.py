"""
One table of exit statuses (platoon_ros.graph.exit_status): each status, returned where it says.

``platoon run`` for every status of the table (5, the slipped run: here its face, test_run_pace
the run), ``platoon check``
and the fixture's ``PlatoonRunError.status`` for theirs, and the table itself in --help, README and
docs/controller_contract.md. The nodes are test/cli/external_paper_node.py, broken on purpose
where a status needs it; an all-digit run id reaches the example CACC as a string.
"""
import json
from pathlib import Path
import signal
import sys
from test.cli.fake_graph import run_through_graph_giving
from test.cli.test_run_graph import PLATOON, RUN_TIMEOUT_S, scenario_file
from test.graph.test_external import EXAMPLE, PAPER_NODE, start_external_run
from test.procs import wait_until
from types import SimpleNamespace

from platoon_ros.cli import run as cli_run
from platoon_ros.cli.main import main
from platoon_ros.core.pacing import PaceVerdict
from platoon_ros.graph.exit_status import ExitStatus, help_epilog, markdown_table, TABLE
from platoon_ros.graph.plan import NodeSpec
from platoon_ros.pytest_plugin import Platoon, PlatoonRunError
import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
CACC_NODE = EXAMPLE / 'platoon_cacc' / 'cacc_node.py'
#: A node command that dies at once, saying why on stderr.
BROKEN = [sys.executable, '-c', 'import sys; print("my node broke: no law", file=sys.stderr); '
          'sys.exit(1)']


def paper_node(fault):
    """Return the command of the paper-law external node, broken by ``fault``."""
    return [sys.executable, str(PAPER_NODE), '--ros-args', '-p', f'fault:={fault}']


def test_the_table_is_in_the_help_the_readme_and_the_contract():
    assert [int(status) for status in TABLE] == [0, 1, 2, 3, 4, 5, 130]
    table = markdown_table()
    for doc in ('README.md', 'docs/controller_contract.md'):
        assert table in (REPO / doc).read_text(), f'{doc} lacks the exit status table'
    assert help_epilog('run').splitlines()[0].startswith('exit status')
    assert 'the realtime run is INVALID: it slipped' in help_epilog('run')


def test_5_is_a_realtime_run_that_slipped_also_without_strict(monkeypatch, capsys):
    assert ExitStatus(5) is ExitStatus.INVALID
    slipped = PaceVerdict(pace=1.0, slipped={'plant': (30, 100)}, slip_max_s=0.02, tick_rtf=0.6,
                          held_pace=0.5)
    runs = []
    monkeypatch.setattr(cli_run, 'run_through_graph',
                        run_through_graph_giving(pace=slipped, calls=runs))
    monkeypatch.setattr(cli_run, 'format_summary', lambda report: 'summary')
    status = main(['run', 'paper_baseline', '--mode', 'realtime', '--pace', '1', '--force-pace',
                   '--quiet'])
    assert status == ExitStatus.INVALID
    assert runs == [('realtime', 1.0, True)]
    out, err = capsys.readouterr()
    assert ('INVALID: the machine did not hold pace 1: 30 of the 100 ticks of plant came late'
            in out)
    assert 'platoon run: error: INVALID' in err


def test_2_bad_input_before_anything_starts(tmp_path, capsys):
    assert main(['run', str(tmp_path / 'nowhere.yaml')]) == ExitStatus.BAD_INPUT
    assert 'scenario file not found' in capsys.readouterr().err
    assert main(['check']) == ExitStatus.BAD_INPUT


def test_parameter_files_quote_strings_so_that_they_keep_their_type():
    spec = NodeSpec('vehicle', 'vehicle', '/vehicle_1', {'run_id': '006643240259', 'index': 1,
                                                         'beta': 120.0, 'mode': 'lockstep'})
    text = spec.params_yaml()
    assert "'run_id': '006643240259'" in text
    assert yaml.safe_load(text)['/**']['ros__parameters'] == spec.parameters


@pytest.mark.slow
def test_0_a_run_that_passes(process_group, tmp_path):
    run = process_group.start('run', PLATOON + ['run', 'compare_base', '--duration', '0.5',
                                                '--composed', '--quiet'])
    assert run.wait(RUN_TIMEOUT_S) == ExitStatus.OK, run.output_tail(40)


@pytest.mark.slow
@pytest.mark.parametrize('status, node, options, words', [
    (ExitStatus.CHECK_FAILED, paper_node('linger'), (), 'was still running'),
    (ExitStatus.PROTOCOL, paper_node('publish_nan'), (), 'PROTOCOL: vehicle 3'),
    (ExitStatus.RUN_FAILED, BROKEN, ('--external-timeout', '5'),
     'external vehicle 3: no node has published'),
], ids=['1_a_node_that_stays_after_the_end', '3_a_refused_control', '4_a_run_that_failed'])
def test_an_external_run_ends_with_the_status_of_the_table(process_group, tmp_path, status, node,
                                                           options, words):
    path = scenario_file(tmp_path, 'base_1s', extends='compare_base', duration_s=1.0)
    run, _, _ = start_external_run(process_group, tmp_path, path, '--composed', *options,
                                   node=node)
    assert run.wait(RUN_TIMEOUT_S) == status, run.output_tail(40)
    assert words in run.stderr()


@pytest.mark.slow
def test_130_ctrl_c(process_group, tmp_path):
    run = process_group.start('run', PLATOON + ['run', 'compare_base', '--duration', '60',
                                                '--composed', '--quiet'])
    wait_until(lambda: 'run dir' in run.stdout() or run.popen.poll() is not None, 120.0,
               'the run started')
    run.send_signal(signal.SIGINT)
    assert run.wait(60.0) == ExitStatus.INTERRUPTED, run.output_tail(40)


@pytest.mark.slow
def test_check_says_the_last_lines_of_a_node_that_exits_early(process_group, tmp_path):
    out = tmp_path / 'check'
    check = process_group.start('check', PLATOON + [
        'check', '--out', str(out), '--scenarios', 'no_delay', '--duration', '1', '--', *BROKEN])
    assert check.wait(RUN_TIMEOUT_S) == ExitStatus.CHECK_FAILED, check.output_tail(40)
    assert 'exited early with status 1' in check.stdout() + check.stderr()
    assert 'last lines of its log:' in check.stdout()
    assert 'my node broke: no law' in check.stdout()
    entry, = json.loads((out / 'check.json').read_text())['scenarios']
    assert 'my node broke: no law' in entry['log_tail']


@pytest.mark.slow
@pytest.mark.parametrize('command, status, words', [
    (paper_node('publish_nan'), ExitStatus.PROTOCOL, 'PROTOCOL: vehicle 2'),
    (BROKEN, ExitStatus.RUN_FAILED, 'my node broke: no law'),
    (paper_node('linger'), ExitStatus.CHECK_FAILED, 'was still running'),
], ids=['refused_control', 'exited_early', 'stayed'])
def test_the_fixture_raises_with_the_status_of_the_table(ros_domain, tmp_path, monkeypatch,
                                                         command, status, words):
    monkeypatch.setenv('ROS_DOMAIN_ID', str(ros_domain))
    with pytest.raises(PlatoonRunError) as raised:
        Platoon(tmp_path).run('compare_base', external={2: command}, duration_s=1.0,
                              composed=True, external_timeout_s=60.0)
    assert raised.value.status == status, str(raised.value)
    assert words in str(raised.value)


@pytest.mark.slow
def test_an_all_digit_run_id_reaches_the_example_cacc_as_a_string(ros_domain, tmp_path,
                                                                  monkeypatch):
    from platoon_ros.graph import runner
    monkeypatch.setenv('ROS_DOMAIN_ID', str(ros_domain))
    monkeypatch.setattr(runner.uuid, 'uuid4',
                        lambda: SimpleNamespace(hex='006643240259' + 'f' * 20))
    done = Platoon(tmp_path).run('compare_base', external={3: [sys.executable, str(CACC_NODE)]},
                                 theta_s=0.2, duration_s=1.0, composed=True)
    params = yaml.safe_load((done.run_dir / 'params' / 'vehicle_3.vehicle.yaml').read_text())
    assert params['/**']['ros__parameters']['run_id'] == '006643240259'
    assert done.traces['t'].size == 101
