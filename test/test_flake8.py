"""
ROS 2's flake8 check of an ament_python package, with ament_flake8's own configuration.

ament_flake8 runs flake8 with the settings every ROS 2 package is held to (its
``configuration/ament_flake8.ini``: 99 columns, google import order, pep257 docstrings, single
quotes, the plugins that requirements.txt pins) over the package, its launch files, the tests and
the benchmarks.
"""
from pathlib import Path

from ament_flake8.main import main_with_errors
import pytest

REPO = Path(__file__).resolve().parents[1]
# What is checked: every Python source of the repository (not the venv or build outputs).
CHECKED = ('platoon_ros', 'launch', 'test', 'bench', 'examples', 'setup.py')


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    rc, errors = main_with_errors(argv=[str(REPO / path) for path in CHECKED])
    assert rc == 0, \
        'Found %d code style errors / warnings:\n' % len(errors) + \
        '\n'.join(errors)
