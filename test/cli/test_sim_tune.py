"""``platoon sim`` and ``platoon tune`` as a user runs them."""
import json
import os
import subprocess
import sys

from platoon_ros.cli.main import main
import pytest

REQUIRED = ('vehicles', 'duration_s', 'collision', 'min_gap_m', 'final_gaps_m',
            'final_rel_speeds_mps', 'max_abs_rel_speed_mps', 'saturated')


def test_sim_writes_summary_json_and_plots(tmp_path, capsys):
    out = tmp_path / 'summary.json'
    assert main([
        'sim', 'paper_delay', '--duration', '3', '--json',
        str(out), '--plots',
        str(tmp_path / 'p')
    ]) == 0
    summary = json.loads(out.read_text())
    assert all(key in summary for key in REQUIRED)
    assert summary['vehicles'] == 6 and summary['duration_s'] == 3.0 and summary[
        'collision'] is False
    pngs = sorted(p.name for p in (tmp_path / 'p').glob('*.png'))
    assert pngs == ['paper_delay_absolute.png', 'paper_delay_relative.png']
    assert all((tmp_path / 'p' / p).stat().st_size > 10_000 for p in pngs)
    assert 'min gap (m)' in capsys.readouterr().out


def test_a_users_file_outside_config_extends_a_shipped_scenario(tmp_path, capsys):
    mine = tmp_path / 'mine.yaml'
    mine.write_text('extends: paper_delay\nname: mine\nduration_s: 0.5\n')
    out = tmp_path / 'summary.json'
    assert main(['sim', str(mine), '--json', str(out)]) == 0
    summary = json.loads(out.read_text())
    assert (summary['scenario'], summary['theta_s'], summary['duration_s']) == ('mine', 0.2, 0.5)
    mine.write_text('extends: paper_dleay\nname: mine\n')
    assert main(['sim', str(mine)]) == 2
    error = capsys.readouterr().err
    looked_for = f"extends: no scenario 'paper_dleay': looked for {tmp_path / 'paper_dleay.yaml'}"
    assert looked_for in error
    assert 'config/scenarios/paper_dleay.yaml' in error


def test_sim_continuous_mode(tmp_path):
    out = tmp_path / 's.json'
    assert main(
        ['sim', 'paper_baseline', '--mode', 'continuous', '--duration', '2', '--json',
         str(out)]) == 0
    assert json.loads(out.read_text())['mode'] == 'continuous'


@pytest.mark.parametrize('argv,words', [
    (['sim', 'no_such_scenario'], "unknown scenario 'no_such_scenario'"),
    (['sim', 'missing.yaml'], 'scenario file not found'),
    (['sim', 'paper_baseline', '--duration', '-5'], '--duration -5: expected a finite number > 0'),
    (['sim', 'paper_baseline', '--duration', '0.001'], '--duration 0.001: expected at least one'),
    (['sim', 'paper_delay', '--mode', 'continuous'], 'the continuous mode is delay-free'),
    (['tune', 'paper_baseline', '--cost', 'g1', '--beta-max', '10'
      ], 'beta_max: expected more than alpha'),
])
def test_bad_input_exits_2_with_one_clear_line(argv, words, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert words in err and 'Traceback' not in err and err.count('\n') == 1


def test_bad_scenario_file_names_the_field(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(
        'name: bad\nduration_s: 10\ncontrol_period_s: 0.01\nvehicles: {count: 3, gamma: 0.01, '
        'drag: 0.4, initial_gap_m: 5, initial_speed_mps: 10}\nfollower: {beta: 20}\n'
        'leader: {profile: constant, torque_nm: 10}\n')
    assert main(['sim', str(bad)]) == 2
    assert 'bad.yaml: follower.beta: vehicle 1 has beta = 20' in capsys.readouterr().err


def test_tune_prints_the_table_and_writes_best_beta(tmp_path, capsys):
    out = tmp_path / 'tune.json'
    assert main([
        'tune', 'paper_baseline', '--cost', 'g2', '--grid', '3', '--duration', '10', '--json',
        str(out), '--plot',
        str(tmp_path / 'tune.png')
    ]) == 0
    report = json.loads(out.read_text())
    assert len(report['grid']) == 3 and report['best_beta'] in [e['beta'] for e in report['grid']]
    assert report['horizon_s'] == 10.0 and report['leader'] == 'pulses'
    assert (tmp_path / 'tune.png').stat().st_size > 5_000
    assert 'best_beta' in capsys.readouterr().out


def test_tune_says_when_its_optimum_lies_at_an_end_of_the_grid(capsys, monkeypatch):
    assert main(['tune', 'paper_baseline', '--cost', 'g2', '--grid', '3', '--duration', '5']) == 0
    out = capsys.readouterr().out
    assert 'best_beta 200.000' in out
    assert ('note: the optimum lies at the upper edge of the grid, --beta-max 200: the cost may '
            'fall further; raise --beta-max') in out
    # at alpha (g2 and g3 over 100 s), from the report of such a grid: the grid cannot go lower
    from platoon_ros.cli import tune as tune_cli
    monkeypatch.setattr(tune_cli, 'tune', lambda *args, **kwargs: {
        'grid': [{'beta': 55.56, 'cost': 1.0}, {'beta': 200.0, 'cost': 2.0}], 'refined': [],
        'best_beta': 55.56, 'best_cost': 1.0, 'grid_edge': 'alpha'})
    assert main(['tune', 'paper_baseline', '--cost', 'g2', '--grid', '2']) == 0
    out = capsys.readouterr().out
    assert 'note: the optimum lies at the lower edge of the grid, alpha = 55.560 1/s' in out
    assert '--refine' in out and '--duration' in out


def test_a_run_a_collision_ended_says_when_and_why(tmp_path, capsys):
    scenario = tmp_path / 'printed.yaml'
    scenario.write_text(
        'extends: paper_delay\nfollower:\n  printed_potential_sign: true\nlimits:\n'
        '  u_min_mps2: -1000000000000.0\n  u_max_mps2: 1000000000000.0\n  allow_reverse: true\n')
    assert main(['sim', str(scenario), '--duration', '5', '--json', str(tmp_path / 's.json')]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first == ('scenario paper_delay (sampled): 6 vehicles, 0.11 s (stopped at 0.11 s of '
                     '5 s: follower 1 collided at t = 0.110 s), theta 0.2 s'), first
    report = json.loads((tmp_path / 's.json').read_text())
    assert report['duration_s'] < report['scenario_duration_s'] == 5.0
    assert main(['sim', 'paper_delay', '--duration', '1']) == 0
    assert 'stopped' not in capsys.readouterr().out


def test_the_platoon_command_is_installed():
    exe = os.path.join(os.path.dirname(sys.executable), 'platoon')
    done = subprocess.run([exe, 'sim', '--help'], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and '--plots' in done.stdout
