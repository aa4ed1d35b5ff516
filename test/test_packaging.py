"""The ament_python package as ROS users get it: package.xml, a colcon build, ``ros2 run``.

The colcon test copies the source tree into a temporary workspace (build/, install/ and log/ all
under pytest's tmp dir, never in the repository), builds it with the venv's colcon, and runs every
console script of setup.py from ``<prefix>/lib/platoon_ros`` with the installed package first on
the path (the venv's editable install of this repository would otherwise shadow it).
"""
import ast
import os
import shutil
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path

import pytest

from test.procs import Child, ProcessGroup

REPO = Path(__file__).resolve().parents[1]
PACKAGE = 'platoon_ros'
REQUIRED_EXEC_DEPENDS = {
    'rclpy', 'std_msgs', 'geometry_msgs', 'sensor_msgs', 'diagnostic_msgs', 'rosgraph_msgs'}
COLCON_TIMEOUT_S = 600.0
RUN_TIMEOUT_S = 60.0
# Not part of the package: the venv, VCS data, build outputs and caches.
NOT_SOURCES = shutil.ignore_patterns(
    '.venv', '.git', 'build', 'install', 'log', 'out', '__pycache__', '*.egg-info',
    '.pytest_cache', '.hypothesis')


def console_scripts() -> dict[str, str]:
    """``name -> 'module:function'`` of setup.py's console_scripts, read without running it."""
    tree = ast.parse((REPO / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'setup':
            for keyword in node.keywords:
                if keyword.arg == 'entry_points':
                    entry_points = ast.literal_eval(keyword.value)
                    return dict(
                        (part.strip() for part in spec.split('=', 1))
                        for spec in entry_points['console_scripts'])
    raise AssertionError('setup.py has no setup(entry_points=...) literal')


def test_package_xml_is_format_3_ament_python_with_the_runtime_depends():
    root = ElementTree.parse(REPO / 'package.xml').getroot()
    assert root.tag == 'package' and root.get('format') == '3'
    assert root.findtext('name') == PACKAGE
    assert root.findtext('export/build_type') == 'ament_python'
    exec_depends = {element.text for element in root.findall('exec_depend')}
    assert REQUIRED_EXEC_DEPENDS <= exec_depends, REQUIRED_EXEC_DEPENDS - exec_depends


def test_setup_py_declares_the_platoon_command():
    assert console_scripts()['platoon'] == 'platoon_ros.cli.main:main'


def run_to_completion(group: ProcessGroup, name: str, argv: list[str], timeout_s: float,
                      cwd: Path) -> Child:
    """Run ``argv`` as child ``name`` of ``group`` and wait for it to exit (at most timeout_s)."""
    child = group.start(name, argv, cwd=cwd)
    child.wait(timeout_s)
    return child


@pytest.fixture(scope='module')
def colcon_prefix(tmp_path_factory):
    """Install prefix of ``platoon_ros`` built by colcon in a temporary workspace."""
    workspace = tmp_path_factory.mktemp('colcon_ws')
    shutil.copytree(REPO, workspace / 'src' / PACKAGE, ignore=NOT_SOURCES)
    group = ProcessGroup({**os.environ, 'COLCON_HOME': str(workspace / 'colcon_home')},
                         workspace / 'output')
    try:
        build = run_to_completion(
            group, 'colcon_build',
            [sys.executable, '-m', 'colcon', '--log-base', 'log', 'build',
             '--base-paths', 'src', '--build-base', 'build', '--install-base', 'install',
             '--event-handlers', 'console_direct+'],
            COLCON_TIMEOUT_S, cwd=workspace)
    finally:
        group.stop_all()
    assert build.popen.returncode == 0, f'colcon build failed\n{build.output_tail(40)}'
    return workspace / 'install' / PACKAGE


def installed_env(prefix: Path) -> dict[str, str]:
    """Environment that resolves ``platoon_ros`` to the install, as colcon's setup scripts do."""
    python = f'python{sys.version_info.major}.{sys.version_info.minor}'
    site_packages = prefix / 'lib' / python / 'site-packages'
    python_path = [str(site_packages), *filter(None, [os.environ.get('PYTHONPATH')])]
    return {
        **os.environ,
        'PYTHONPATH': os.pathsep.join(python_path),
        'AMENT_PREFIX_PATH': os.pathsep.join([str(prefix), sys.prefix]),
    }


def ros2_run_executables(prefix_path: str) -> dict[str, Path]:
    """What ``ros2 run platoon_ros NAME`` can run: the package's prefix from the ament index of
    AMENT_PREFIX_PATH, then the executable files in ``<prefix>/lib/platoon_ros``."""
    for prefix in prefix_path.split(os.pathsep):
        marker = Path(prefix) / 'share' / 'ament_index' / 'resource_index' / 'packages' / PACKAGE
        if marker.is_file():
            lib_dir = Path(prefix) / 'lib' / PACKAGE
            return {path.name: path for path in sorted(lib_dir.iterdir())
                    if path.is_file() and os.access(path, os.X_OK)}
    raise AssertionError(f'{PACKAGE} is not in the ament index of {prefix_path}')


@pytest.fixture
def installed_group(colcon_prefix, tmp_path):
    """A ProcessGroup whose children resolve platoon_ros to the colcon install."""
    group = ProcessGroup(installed_env(colcon_prefix), tmp_path / 'output')
    try:
        yield group
    finally:
        group.stop_all()


@pytest.mark.slow
def test_every_console_script_runs_with_help_from_the_install(installed_group, tmp_path):
    executables = ros2_run_executables(installed_group.env['AMENT_PREFIX_PATH'])
    assert set(console_scripts()) <= set(executables), executables
    for name in console_scripts():
        run = run_to_completion(installed_group, name, [str(executables[name]), '--help'],
                                RUN_TIMEOUT_S, cwd=tmp_path)
        assert run.popen.returncode == 0, f'{name} --help failed\n{run.output_tail()}'
        assert run.stdout().startswith('usage:'), f'{name} --help printed:\n{run.stdout()}'


@pytest.mark.slow
def test_installed_package_is_the_one_imported_and_finds_its_config(
        colcon_prefix, installed_group, tmp_path):
    probe = ('import platoon_ros\n'
             'from platoon_ros.cli.ros_env import config_path\n'
             'print(platoon_ros.__file__)\n'
             'print(config_path("fastdds_localhost.xml"))\n')
    run = run_to_completion(installed_group, 'import_probe', [sys.executable, '-c', probe],
                            RUN_TIMEOUT_S, cwd=tmp_path)
    assert run.popen.returncode == 0, run.output_tail()
    module_file, profile = (Path(line) for line in run.stdout().splitlines())
    assert module_file.is_relative_to(colcon_prefix), module_file
    assert profile == colcon_prefix / 'share' / PACKAGE / 'config' / 'fastdds_localhost.xml'


@pytest.mark.slow
def test_package_xml_config_and_launch_files_are_installed_in_share(colcon_prefix):
    share = colcon_prefix / 'share' / PACKAGE
    assert (share / 'package.xml').read_bytes() == (REPO / 'package.xml').read_bytes()
    for directory in ('config', 'launch'):
        assert (share / directory).is_dir(), f'share/{PACKAGE}/{directory} not installed'
        shipped = {path.relative_to(REPO) for path in (REPO / directory).rglob('*')
                   if path.is_file()}
        installed = {path.relative_to(share) for path in (share / directory).rglob('*')
                     if path.is_file()}
        assert shipped == installed, f'{directory}/ differs: {shipped ^ installed}'
    assert (share / 'config' / 'fastdds_localhost.xml').is_file()


@pytest.mark.slow
def test_tests_and_benchmarks_are_not_installed(colcon_prefix):
    site_packages = next(colcon_prefix.glob('lib/python*/site-packages'))
    assert sorted(path.name for path in site_packages.iterdir()
                  if not path.name.endswith('.egg-info')) == [PACKAGE]
