"""
Where ``platoon run`` keeps its files.

A temporary run directory, removed at the end unless ``--keep`` or a failure after the nodes
started; nothing at all when its arguments are refused.
"""
import tempfile

from platoon_ros.cli.main import main
from platoon_ros.graph.run_dir import run_directory
import pytest


@pytest.fixture
def temp(tmp_path, monkeypatch):
    """Make the system temp directory, for this test, an empty directory under tmp_path."""
    path = tmp_path / 'temp'
    path.mkdir()
    monkeypatch.setattr(tempfile, 'tempdir', str(path))
    return path


@pytest.mark.parametrize('argv', [
    ['run', 'paper_delay', '--record', 'EXISTING'],
    ['run', 'no_such_scenario'],
    ['run', 'paper_delay', '--duration', '-1'],
])
def test_refused_arguments_leave_nothing(temp, tmp_path, argv, capsys):
    existing = tmp_path / 'bag'
    existing.mkdir()
    assert main([str(existing) if a == 'EXISTING' else a for a in argv]) == 2
    assert 'error:' in capsys.readouterr().err
    assert list(temp.iterdir()) == []


def test_an_unknown_option_leaves_nothing(temp):
    with pytest.raises(SystemExit):
        main(['run', 'paper_delay', '--speed', '2'])
    assert list(temp.iterdir()) == []


def test_the_temporary_run_directory_is_removed_after_a_run(temp):
    with run_directory(None, 'paper_delay') as directory:
        assert directory.path.parent == temp
        assert directory.path.name.startswith('platoon_paper_delay_')
        (directory.path / 'logs').mkdir()
        directory.failed = False
    assert list(temp.iterdir()) == []


def test_ctrl_c_and_a_failure_before_the_nodes_started_leave_nothing(temp):
    with pytest.raises(KeyboardInterrupt), run_directory(None, 'paper_delay') as directory:
        (directory.path / 'logs').mkdir()
        raise KeyboardInterrupt
    with pytest.raises(RuntimeError), run_directory(None, 'paper_delay'):
        raise RuntimeError('no ROS domain')
    assert list(temp.iterdir()) == []


def test_a_failed_run_and_keep_keep_it_and_say_where(temp, capsys):
    with pytest.raises(RuntimeError), run_directory(None, 'paper_delay') as failed:
        (failed.path / 'logs').mkdir()
        raise RuntimeError('the plant exited with status 1')
    with run_directory(None, 'paper_delay') as exit_1:
        (exit_1.path / 'logs').mkdir()
    with run_directory(None, 'paper_delay', keep=True) as kept:
        kept.failed = False
    assert sorted(temp.iterdir()) == sorted([failed.path, exit_1.path, kept.path])
    err = capsys.readouterr().err
    for directory in (failed, exit_1, kept):
        assert f'platoon run: the run directory is kept: {directory.path}' in err


def test_a_given_run_directory_is_kept(temp, tmp_path):
    with run_directory(tmp_path / 'mine', 'paper_delay') as directory:
        directory.path.mkdir()
    assert directory.path.is_dir() and list(temp.iterdir()) == []
