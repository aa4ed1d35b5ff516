"""
``make demo`` twice into the same OUT: both succeed, the second replaces the first's outputs.

The Makefile's own recipe (sim, run with --run-dir and --record, report), shortened to a 2 s
scenario with ``DURATION``; the venv is taken as made (``-o``), so the test never reinstalls it.
"""
import json
from pathlib import Path
import subprocess

import pytest

REPO = Path(__file__).resolve().parents[1]
#: How long one demo may take on a loaded 2-core machine (s, wall): 12 processes start and stop.
DEMO_TIMEOUT_S = 480.0
OUTPUTS = ('sim_summary.json', 'sim_plots', 'run_summary.json', 'run_plots', 'run', 'bag',
           'report/index.html', 'report/report.json')


def demo(out):
    """Run ``make demo OUT=out DURATION=2``; return the finished process."""
    return subprocess.run(
        ['make', '-C', str(REPO), '-o', '.venv/.installed', 'demo', f'OUT={out}', 'DURATION=2'],
        capture_output=True, text=True, timeout=DEMO_TIMEOUT_S, stdin=subprocess.DEVNULL)


def snapshot(out):
    """
    Return ``{relative path: modification time (ns)}`` of every file under ``out``.

    rcl's log files (``run/logs/ros``) left out: their names hold the process ids.
    """
    return {str(p.relative_to(out)): p.stat().st_mtime_ns for p in out.rglob('*')
            if p.is_file() and not p.relative_to(out).is_relative_to('run/logs/ros')}


@pytest.mark.slow
def test_make_demo_twice_replaces_the_first_demos_outputs(tmp_path):
    out = tmp_path / 'demo'
    first = demo(out)
    assert first.returncode == 0, first.stdout[-3000:] + first.stderr[-3000:]
    for name in OUTPUTS:
        assert (out / name).exists(), name
    before = snapshot(out)
    first_run = json.loads((out / 'run_summary.json').read_text())
    second = demo(out)
    assert second.returncode == 0, second.stdout[-3000:] + second.stderr[-3000:]
    after = snapshot(out)
    assert set(after) == set(before), 'the second demo sits beside the first instead of replacing'
    older = sorted(name for name in after if after[name] <= before[name])
    assert not older, f'not replaced by the second demo: {older}'
    second_run = json.loads((out / 'run_summary.json').read_text())
    assert second_run['duration_s'] == first_run['duration_s'] == 2.0
    report = json.loads((out / 'report' / 'report.json').read_text())
    assert report['complete'], report['warnings']
