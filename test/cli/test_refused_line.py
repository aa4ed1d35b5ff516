"""``platoon run``'s ``refused messages`` line and JSON key (RunResult.refused)."""
import json

from platoon_ros.cli import run as cli_run
from platoon_ros.cli.main import main
from platoon_ros.graph.result import RunResult


def _run_through_graph(refused):
    def run_through_graph(scenario, mode, **options):
        summary = {'scenario': scenario.name, 'duration_s': scenario.duration_s,
                   'collision': False, 'min_gap_m': 5.0}
        return RunResult(summary=summary, traces={}, health=None,
                         timing={'startup_s': 1.0, 'run_wall_s': 2.0, 'resident_mib': {},
                                 'proportional_mib': {}},
                         wall_s=3.0, bag=None, run_dir=None, bag_problems=[],
                         external_problems=[], sim_result=None, pace=None, refused=refused)
    return run_through_graph


def test_refused_messages_are_counted_per_node_on_one_line_and_in_the_json(
        monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(cli_run, 'run_through_graph',
                        _run_through_graph({'platoon/vehicle_3': 40, 'platoon/plant': 2}))
    monkeypatch.setattr(cli_run, 'format_summary', lambda report: 'summary')
    path = tmp_path / 'summary.json'
    assert main(['run', 'paper_delay', '--quiet', '--json', str(path)]) == 0
    out = capsys.readouterr().out
    assert ("refused messages     42 from publishers outside the run's plan (plant 2, "
            'vehicle_3 40)') in out.splitlines()
    assert json.loads(path.read_text())['refused_messages'] == {'platoon/vehicle_3': 40,
                                                                'platoon/plant': 2}


def test_a_run_without_refused_messages_has_neither(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(cli_run, 'run_through_graph', _run_through_graph({}))
    monkeypatch.setattr(cli_run, 'format_summary', lambda report: 'summary')
    path = tmp_path / 'summary.json'
    assert main(['run', 'paper_delay', '--quiet', '--json', str(path)]) == 0
    assert 'refused messages' not in capsys.readouterr().out
    assert 'refused_messages' not in json.loads(path.read_text())
