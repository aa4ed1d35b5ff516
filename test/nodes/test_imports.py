"""The node executables load what they need at run time and nothing else (memory per process)."""

import json
import subprocess
import sys

from platoon_ros.graph.plan import EXECUTABLES

#: Modules no node process needs: plotting, the report, scipy, the offline simulator and tuner,
#: the command line.
NOT_AT_RUN_TIME = (
    'matplotlib',
    'scipy',
    'PIL',
    'platoon_ros.report',
    'platoon_ros.cli',
    'platoon_ros.core.simulator',
    'platoon_ros.core.tuning',
    'platoon_ros.core.metrics',
)


def test_the_node_modules_import_no_plotting_report_or_scipy():
    modules = sorted({*EXECUTABLES.values(), 'platoon_ros.nodes.composed'})
    code = f'import sys, json, {", ".join(modules)}; print(json.dumps(sorted(sys.modules)))'
    loaded = json.loads(
        subprocess.run(
            [sys.executable, '-c', code], capture_output=True, text=True, check=True
        ).stdout
    )
    unwanted = [
        name
        for name in loaded
        if any(name == bad or name.startswith(bad + '.') for bad in NOT_AT_RUN_TIME)
    ]
    assert modules[0] in loaded and not unwanted, f'the node modules import {unwanted}'
