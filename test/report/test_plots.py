"""
platoon_ros.report.plots: the residual plot of a run with the own-sensor check on.

Written by ``platoon sim --plots`` (plot_run) beside the absolute and relative plots, by ``platoon
attack`` for every defended row, and shown with its caption on the report's page; a run without
the check has none.
"""
from test.core.scenarios import SCENARIO_DIR

from platoon_ros.cli.main import main
from platoon_ros.core.attack import Attack
from platoon_ros.core.attack_study import STUDY_NOISE, study_scenario, with_noise
from platoon_ros.core.metrics import follower_metrics, summary
from platoon_ros.core.scenario import load_scenario
from platoon_ros.core.simulator import simulate_sampled
from platoon_ros.report.html import RESIDUAL_CAPTION, write_index
from platoon_ros.report.plots import plot_run

PNG = b'\x89PNG\r\n\x1a\n'


def _attacked(defended):
    base = with_noise(load_scenario(SCENARIO_DIR / 'paper_delay.yaml').with_duration(3.0),
                      STUDY_NOISE)
    attack = Attack(kind='bias', link=3, start_s=1.5, duration_s=1.0, value=2.0)
    return study_scenario(base, attack, defended)


def test_an_attacked_defended_run_has_a_residual_plot_and_the_page_shows_it(tmp_path):
    scenario = _attacked(True)
    result = simulate_sampled(scenario)
    assert result.extra['detections'][2], 'the bias is detected: the plot marks it'
    images = plot_run(result, scenario, tmp_path)
    assert [path.name for path in images] == [f'{scenario.name}_{kind}.png' for kind in
                                              ('absolute', 'relative', 'residuals')]
    assert images[2].read_bytes()[:8] == PNG and images[2].stat().st_size > 10_000
    report = {**summary(scenario, result), 'followers': follower_metrics(result, scenario),
              'bag': 'offline', 'messages': 0, 'topics': {}, 'warnings': [], 'links': []}
    page = write_index(report, images, tmp_path).read_text()
    assert f'<img src="{scenario.name}_residuals.png" alt="{scenario.name}_residuals">' \
        f'{RESIDUAL_CAPTION}</figure>' in page
    assert page.count(RESIDUAL_CAPTION) == 1


def test_without_the_check_there_is_no_residual_plot(tmp_path):
    scenario = _attacked(False)
    result = simulate_sampled(scenario)
    assert 'residuals' not in result.extra
    assert [path.name for path in plot_run(result, scenario, tmp_path)] == [
        f'{scenario.name}_absolute.png', f'{scenario.name}_relative.png']


def test_platoon_attack_writes_a_residual_plot_per_defended_row(tmp_path, capsys):
    out = tmp_path / 'out'
    assert main(['attack', 'paper_delay', '--attacks', 'bias,freeze', '--start', '1.5',
                 '--length', '1', '--duration', '3', '--out', str(out), '--quiet']) == 0
    written = sorted(path.name for path in out.glob('*.png'))
    assert written == ['paper_delay_bias_residuals.png', 'paper_delay_freeze_residuals.png',
                       'paper_delay_gaps.png']
    assert all((out / name).read_bytes()[:8] == PNG for name in written)
    assert f"plot: {out / 'paper_delay_bias_residuals.png'}" in capsys.readouterr().out
