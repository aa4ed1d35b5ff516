"""The ``platoon`` command line: help texts in plain words, each command's usage on its errors."""
import os
import re
import signal
import subprocess
import sys
from test.procs import default_sigint, wait_until
import time

from platoon_ros.cli.main import build_parser, main
from platoon_ros.help_text import plain
import pytest

#: reStructuredText markup that must not reach a help text: roles and double-backquoted literals.
RST = re.compile(r':[a-z]+:`|``')


def commands():
    """Every ``platoon`` subcommand, by name."""
    parser = build_parser()
    (action,) = [a for a in parser._actions if a.dest == 'command']
    return action.choices


def test_plain_drops_roles_and_literals():
    text = plain('``platoon run SCENARIO``: see :func:`~platoon_ros.graph.runner.run_graph` and\n'
                 '    :data:`platoon_ros.nodes.interfaces.CLOCK`, '
                 ':meth:`the monitor <RunMonitor.watch>`.')
    assert text == ('platoon run SCENARIO: see run_graph and\n'
                    'platoon_ros.nodes.interfaces.CLOCK, the monitor.')


def test_the_help_of_platoon_has_no_markup(capsys):
    with pytest.raises(SystemExit) as done:
        main(['--help'])
    assert done.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith('usage: platoon') and not RST.search(out), out


@pytest.mark.parametrize('name', sorted(commands()))
def test_every_command_has_a_help_in_plain_words(name, capsys):
    with pytest.raises(SystemExit) as done:
        main([name, '--help'])
    assert done.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f'usage: platoon {name}'), out
    assert not RST.search(out), f'platoon {name} --help shows markup: {RST.findall(out)}\n{out}'
    assert 'platoon_ros.' not in out.split('options:')[0], "no module paths: a user's help"
    assert '\n\n' in out.split('options:')[0], 'the paragraphs of the description are kept'


@pytest.mark.parametrize('name', sorted(commands()))
def test_a_bad_option_prints_the_usage_of_its_command(name, capsys):
    with pytest.raises(SystemExit) as done:
        main([name, '--no-such-option', '2'])
    assert done.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(f'usage: platoon {name} '), err
    assert f'platoon {name}: error:' in err, err


def test_platoon_run_with_an_unknown_option_shows_runs_usage(capsys):
    with pytest.raises(SystemExit):
        main(['run', 'paper_delay', '--speed', '2'])
    err = capsys.readouterr().err
    assert err.startswith('usage: platoon run [-h]'), err
    assert err.rstrip().endswith('platoon run: error: unrecognized arguments: --speed 2'), err


def test_output_cut_short_by_the_reader_is_no_error():
    # ``platoon sim ... | head -0``: the reader has closed the pipe before the first line comes.
    proc = subprocess.Popen([sys.executable, '-m', 'platoon_ros.cli.main', 'sim', 'paper_delay',
                             '--duration', '0.1'], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0 and b'Traceback' not in err and b'BrokenPipe' not in err, err


def _maps(pid):
    try:
        with open(f'/proc/{pid}/maps') as f:
            return f.read()
    except OSError:  # ended
        return None


@pytest.mark.parametrize('loading', ['numpy/', 'rclpy/'])
def test_ctrl_c_while_platoon_imports_is_an_interruption_without_traceback(loading):
    # The console script a user runs, interrupted once it has begun to load numpy (then rclpy):
    # the SIGINT lands in the imports.
    script = os.path.join(os.path.dirname(sys.executable), 'platoon')
    proc = subprocess.Popen([script, 'sim', 'paper_delay', '--duration', '30', '--quiet'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            preexec_fn=default_sigint)  # even under a pytest that ignores it
    try:
        wait_until(lambda: loading in (_maps(proc.pid) or loading), 30, f'{loading} mapped',
                   step=lambda: time.sleep(0.001))
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert err.decode() == 'platoon: interrupted\n', err
