"""ROS 2's docstring check of an ament_python package: ament_pep257 with its ament convention."""
from pathlib import Path

from ament_pep257.main import main
import pytest

REPO = Path(__file__).resolve().parents[1]
# What is checked: every Python source of the repository (not the venv or build outputs).
CHECKED = ('platoon_ros', 'launch', 'test', 'bench', 'examples', 'setup.py')


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    rc = main(argv=[str(REPO / path) for path in CHECKED])
    assert rc == 0, 'Found code style errors / warnings'
