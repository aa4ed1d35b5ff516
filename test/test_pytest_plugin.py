"""
The ``platoon`` pytest fixture (platoon_ros/pytest_plugin.py), as a user's project uses it.

A throwaway project outside the repository: its own directory with one test file and its own
controller (a copy of examples/platoon_cacc's node), and its own venv into which this package is
pip-installed (the venv sees the repository venv's libraries, rclpy among them, through a .pth
file, instead of downloading them again). Its pytest finds the fixture through the ``pytest11``
entry point and passes, in lockstep and with a 0.3 s delay on every link.
"""
from pathlib import Path
import shutil
import subprocess
import sys
import sysconfig
from test.procs import ProcessGroup
from test.test_packaging import NOT_SOURCES

import pytest

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
CONTROLLER = REPO / 'examples' / 'platoon_cacc' / 'platoon_cacc' / 'cacc_node.py'
INSTALL_TIMEOUT_S = 300.0
PYTEST_TIMEOUT_S = 300.0

USER_TEST = """
import sys
from pathlib import Path

import numpy as np
import pytest

CACC = [sys.executable, str(Path(__file__).with_name('my_cacc.py'))]


@pytest.mark.parametrize('delay_s', [None, 0.3])
def test_my_cacc(platoon, delay_s):
    run = platoon.run('compare_base', external={3: CACC}, delay_s=delay_s, theta_s=0.2,
                      duration_s=1.0, composed=True)
    assert not run.summary['collision']
    assert run.traces['y'].shape == (101, 6) and isinstance(run.traces['gaps_m'], np.ndarray)
    assert (run.bag / 'metadata.yaml').exists()
"""


def test_a_throwaway_project_tests_its_controller_with_the_fixture(tmp_path, ros_domain):
    from platoon_ros.graph.ros_env import ros_environment
    project = tmp_path / 'my_project'
    project.mkdir()
    shutil.copy(CONTROLLER, project / 'my_cacc.py')
    (project / 'test_my_cacc.py').write_text(USER_TEST)
    venv = tmp_path / 'venv'
    subprocess.run([sys.executable, '-m', 'venv', '--without-pip', str(venv)], check=True,
                   timeout=60)
    python = venv / 'bin' / 'python'
    site = subprocess.run(
        [str(python), '-c', 'import sysconfig; print(sysconfig.get_path("purelib"))'],
        check=True, capture_output=True, text=True).stdout.strip()
    Path(site, 'repository_venv.pth').write_text(sysconfig.get_path('purelib') + '\n')
    source = tmp_path / 'platoon_ros_src'  # setuptools builds in the source tree: a copy of it
    shutil.copytree(REPO, source, ignore=NOT_SOURCES)
    install = subprocess.run([str(python), '-m', 'pip', 'install', '--quiet', '--no-deps',
                              '--no-build-isolation', '--disable-pip-version-check', str(source)],
                             capture_output=True, text=True, timeout=INSTALL_TIMEOUT_S,
                             cwd=tmp_path)
    assert install.returncode == 0, install.stderr[-2000:]
    group = ProcessGroup(ros_environment(ros_domain), tmp_path / 'procs')
    try:
        child = group.start('pytest', [str(python), '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
                                       str(project)], cwd=project)
        status = child.wait(PYTEST_TIMEOUT_S)
    finally:
        group.stop_all()
    assert status == 0, child.output_tail(60)
    assert '2 passed' in child.stdout()
    installed = subprocess.run(
        [str(python), '-c', 'import platoon_ros; print(platoon_ros.__file__)'],
        capture_output=True, text=True, cwd=tmp_path).stdout
    assert installed.startswith(str(venv)), f'the project used {installed}, not its own install'
