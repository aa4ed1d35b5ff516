"""
Output options checked before a command starts (platoon_ros.cli.outputs).

For every subcommand with an output option, a path that cannot be made and a path of the wrong
kind: exit status 2, one line on stderr naming the option, nothing started (what would run the
graph, the simulator, the report or the recorder fails the test if called) and nothing left in the
working directory. In process (``platoon_ros.cli.main.main``), in a working directory of the test.
"""
from test.cli.platoon_bags import write_simulated_bag
from test.core.scenarios import SCENARIO_DIR

from platoon_ros.cli import attack, check, compare, record, report, run, sim, tune
from platoon_ros.cli.common import CliError
from platoon_ros.cli.main import main
from platoon_ros.cli.outputs import check_output, DIRECTORY, FILE, NEW_DIRECTORY, replaced
import pytest

#: A path no one can make: /proc takes no new entries, not even root's.
UNWRITABLE = '/proc/platoon_nope/out'

#: subcommand: (its command line before the option, after it, [(output option, kind)])
COMMANDS = {
    'sim': (['sim', 'paper_delay', '--duration', '1'], [],
            [('--json', FILE), ('--plots', DIRECTORY)]),
    'run': (['run', 'paper_delay', '--duration', '1'], [],
            [('--json', FILE), ('--plots', DIRECTORY), ('--record', NEW_DIRECTORY),
             ('--run-dir', NEW_DIRECTORY)]),
    'report': (['report', 'BAG'], [], [('--json', FILE), ('--plots', DIRECTORY)]),
    'tune': (['tune', 'paper_baseline', '--cost', 'g1', '--grid', '2', '--duration', '1'], [],
             [('--json', FILE), ('--plot', FILE)]),
    'compare': (['compare', 'compare_car', '--controllers', 'paper', '--delays', '0',
                 '--duration', '1'], [], [('--out', DIRECTORY)]),
    'check': (['check', '--scenarios', 'no_delay', '--duration', '1'], ['--', 'true'],
              [('--out', DIRECTORY)]),
    'record': (['record'], [], [('--output', NEW_DIRECTORY)]),
    'attack': (['attack', 'paper_delay', '--attacks', 'bias', '--duration', '1'], [],
               [('--out', DIRECTORY)]),
}
CASES = [(command, option, kind, bad) for command, (_, _, options) in COMMANDS.items()
         for option, kind in options for bad in ('unwritable', 'wrong kind')]


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    """Return a recorded run's bag for ``platoon report`` (1 s of paper_delay, no vehicles)."""
    path = tmp_path_factory.mktemp('outputs') / 'bag'
    write_simulated_bag(path, SCENARIO_DIR / 'paper_delay.yaml', 1.0, vehicles=False)
    return path


@pytest.fixture
def nothing_starts(monkeypatch):
    """Make whatever would start a graph, a simulation, a report or a recorder fail the test."""
    def started(*args, **kwargs):
        raise AssertionError('the command started before it checked its outputs')
    for module, name in ((run, 'run_through_graph'), (sim, 'simulate_sampled'),
                         (tune, 'tune'), (report, 'build_report'), (compare, 'run_comparison'),
                         (check, 'check_one'), (record, 'Recorder'), (attack, 'run_study')):
        monkeypatch.setattr(module, name, started)


def wrong_kind(tmp_path, kind):
    """Return an existing path that is not of ``kind``: a directory for a file, else a file."""
    if kind == DIRECTORY:
        path = tmp_path / 'a_file'
        path.write_text('mine\n')
    else:
        path = tmp_path / 'a_directory'
        path.mkdir()
        (path / 'mine.txt').write_text('mine\n')
    return path.name


@pytest.mark.parametrize('command, option, kind, bad', CASES,
                         ids=[f'{c}-{o}-{b}' for c, o, _, b in CASES])
def test_a_bad_output_is_refused_before_anything_starts(command, option, kind, bad, bag,
                                                        nothing_starts, tmp_path, monkeypatch,
                                                        capsys):
    monkeypatch.chdir(tmp_path)
    value = UNWRITABLE if bad == 'unwritable' else wrong_kind(tmp_path, kind)
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob('*'))
    head, tail, _ = COMMANDS[command]
    head = [str(bag) if word == 'BAG' else word for word in head]
    status = main(head + [option, value] + tail)
    out, err = capsys.readouterr()
    assert status == 2
    assert out == ''
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f'platoon: error: {option} {value}: ')
    assert f'expected a {kind}' in lines[0]
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob('*')) == before


def test_paths_of_the_right_kind_pass_and_nothing_is_made(tmp_path):
    (tmp_path / 'old.json').write_text('{}\n')
    (tmp_path / 'plots').mkdir()
    check_output('--json', tmp_path / 'old.json', FILE)
    check_output('--json', tmp_path / 'new' / 'deeper' / 'x.json', FILE)
    check_output('--plots', tmp_path / 'plots', DIRECTORY)
    check_output('--plots', tmp_path / 'new_plots', DIRECTORY)
    check_output('--record', tmp_path / 'new' / 'bag', NEW_DIRECTORY)
    assert sorted(p.name for p in tmp_path.iterdir()) == ['old.json', 'plots']


def test_a_path_below_a_file_and_a_broken_link_are_refused(tmp_path):
    (tmp_path / 'file').write_text('x\n')
    with pytest.raises(CliError, match=r'^--json .*/file/x.json: .*/file is not a directory'):
        check_output('--json', tmp_path / 'file' / 'x.json', FILE)
    (tmp_path / 'link').symlink_to(tmp_path / 'nowhere')
    with pytest.raises(CliError, match='broken symbolic link; expected a new directory'):
        check_output('--record', tmp_path / 'link', NEW_DIRECTORY)


def test_an_unknown_kind_is_a_programming_error():
    with pytest.raises(ValueError, match='kind must be one of'):
        check_output('--json', 'x.json', 'folder')


def test_the_runs_of_an_earlier_command_under_out_are_replaced(tmp_path):
    runs = tmp_path / 'out' / 'runs'
    (runs / '00_paper_theta0').mkdir(parents=True)
    (runs / '00_paper_theta0' / 'ground_truth').mkdir()
    assert replaced(runs) == runs and not runs.exists() and (tmp_path / 'out').is_dir()
    assert replaced(tmp_path / 'never_made') == tmp_path / 'never_made'
