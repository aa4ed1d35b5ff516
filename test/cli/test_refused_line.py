"""``platoon run``'s ``refused messages`` line and JSON key (RunResult.refused)."""
import json
from test.cli.fake_graph import run_through_graph_giving

from platoon_ros.cli import run as cli_run
from platoon_ros.cli.main import main


def test_refused_messages_are_counted_per_node_on_one_line_and_in_the_json(
        monkeypatch, capsys, tmp_path):
    refused = {'platoon/vehicle_3': 40, 'platoon/plant': 2}
    monkeypatch.setattr(cli_run, 'run_through_graph', run_through_graph_giving(refused=refused))
    monkeypatch.setattr(cli_run, 'format_summary', lambda report: 'summary')
    path = tmp_path / 'summary.json'
    assert main(['run', 'paper_delay', '--quiet', '--json', str(path)]) == 0
    out = capsys.readouterr().out
    assert ("refused messages     42 from publishers outside the run's plan (plant 2, "
            'vehicle_3 40)') in out.splitlines()
    assert json.loads(path.read_text())['refused_messages'] == {'platoon/vehicle_3': 40,
                                                                'platoon/plant': 2}


def test_a_run_without_refused_messages_has_neither(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(cli_run, 'run_through_graph', run_through_graph_giving())
    monkeypatch.setattr(cli_run, 'format_summary', lambda report: 'summary')
    path = tmp_path / 'summary.json'
    assert main(['run', 'paper_delay', '--quiet', '--json', str(path)]) == 0
    assert 'refused messages' not in capsys.readouterr().out
    assert 'refused_messages' not in json.loads(path.read_text())
