"""
The ament_python package as ROS users get it: package.xml, a colcon build, ``ros2 run``.

package.xml declares exactly what launch/, platoon_ros/ and test/ import (derived with ``ast``,
mapped to rosdep keys through DEPENDENCY_KEYS), and .gitignore hides no tracked file.

The colcon test copies the source tree into a temporary workspace (build/, install/ and log/ all
under pytest's tmp dir, never in the repository), builds it with the venv's colcon, and runs every
console script of setup.py from ``<prefix>/lib/platoon_ros`` with the installed package first on
the path (the venv's editable install of this repository would otherwise shadow it).
"""
import ast
import os
from pathlib import Path
import shutil
import subprocess
import sys
from test.procs import Child, ProcessGroup, wait_until
import xml.etree.ElementTree as ElementTree

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = 'platoon_ros'
# Import name (top-level module) -> its package.xml key: a ROS package by its name, a Python
# library by its rosdep key (package.xml says why some keys end in -pip).
DEPENDENCY_KEYS = {
    'ament_flake8': 'ament_flake8',
    'ament_index_python': 'ament_index_python',
    'ament_pep257': 'ament_pep257',
    'builtin_interfaces': 'builtin_interfaces',
    'diagnostic_msgs': 'diagnostic_msgs',
    'geometry_msgs': 'geometry_msgs',
    'launch': 'launch',
    'launch_ros': 'launch_ros',
    'rcl_interfaces': 'rcl_interfaces',
    'rclpy': 'rclpy',
    'rosgraph_msgs': 'rosgraph_msgs',
    'sensor_msgs': 'sensor_msgs',
    'std_msgs': 'std_msgs',
    'visualization_msgs': 'visualization_msgs',
    'foxglove': 'python3-foxglove-sdk-pip',
    'hypothesis': 'python3-hypothesis',
    'lz4': 'python3-lz4',
    'matplotlib': 'python3-matplotlib',
    'mcap': 'python3-mcap-pip',
    'mcap_ros2': 'python3-mcap-ros2-support-pip',
    'numpy': 'python3-numpy',
    'PIL': 'python3-pil',
    'pytest': 'python3-pytest',
    'rosbags': 'python3-rosbags-pip',
    'scipy': 'python3-scipy',
    'tqdm': 'python3-tqdm',
    'websockets': 'python3-websockets',
    'yaml': 'python3-yaml',
    'zstandard': 'python3-zstandard',
}
# Test dependencies that no test imports, and what needs them.
TEST_DEPENDS_WITHOUT_IMPORT = {
    'python3-pytest-timeout': "pytest.ini's timeout",
    'python3-pytest-rerunfailures-pip': '@pytest.mark.flaky(reruns=...)',
    'python3-pytest-xdist': "the Makefile's pytest -n 2",
    'python3-colcon-common-extensions': "this file's colcon build",
}
# Whose imports are run-time (exec_depend) and test-only (test_depend) dependencies.
RUNTIME_SOURCES = ('launch', 'platoon_ros')
TEST_SOURCES = ('test',)
# The repository's own modules: the package, the tests, and bench/'s scripts (a test reuses one).
LOCAL_MODULES = {PACKAGE, 'test'} | {path.stem for path in (REPO / 'bench').glob('*.py')}
COLCON_TIMEOUT_S = 600.0
RUN_TIMEOUT_S = 60.0
# Not part of the package: the venv, VCS data, build outputs and caches.
NOT_SOURCES = shutil.ignore_patterns(
    '.venv', '.git', 'build', 'install', 'log', 'out', '__pycache__', '*.egg-info',
    '.pytest_cache', '.hypothesis', 'examples')
#: The example package of an external controller, built beside the package (its own package.xml).
EXAMPLE = REPO / 'examples' / 'platoon_cacc'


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


def imports(root: Path, directories: tuple[str, ...]) -> dict[str, list[str]]:
    """
    Top-level module -> the files (relative to root) of ``directories`` that import it.

    Outside the standard library and this package: every ``import x`` and ``from x import``, also
    inside functions; relative imports are the package's own.
    """
    found: dict[str, list[str]] = {}
    for directory in directories:
        for path in sorted((root / directory).rglob('*.py')):
            for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
                if isinstance(node, ast.Import):
                    names = [alias.name for alias in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0:
                    names = [node.module]
                else:
                    continue
                for top in {name.split('.')[0] for name in names}:
                    if top not in sys.stdlib_module_names and top not in LOCAL_MODULES:
                        found.setdefault(top, []).append(str(path.relative_to(root)))
    return found


def dependency_problems(root: Path) -> list[str]:
    """
    Return what package.xml of ``root`` gets wrong about its sources' imports, a line each.

    An import without a DEPENDENCY_KEYS entry or without its exec_depend (launch/, platoon_ros/) or
    test_depend (imported only by test/), and a declared key that nothing needs.
    """
    package_xml = ElementTree.parse(root / 'package.xml').getroot()
    declared = {tag: {element.text for element in package_xml.findall(tag)}
                for tag in ('exec_depend', 'test_depend')}
    runtime = imports(root, RUNTIME_SOURCES)
    test_only = {name: files for name, files in imports(root, TEST_SOURCES).items()
                 if name not in runtime}
    problems, needed = [], {'exec_depend': set(), 'test_depend': set(TEST_DEPENDS_WITHOUT_IMPORT)}
    for tag, found, importers in (('exec_depend', runtime, 'no import of launch/ or platoon_ros/'),
                                  ('test_depend', test_only, 'nothing only test/ imports')):
        for name, files in sorted(found.items()):
            key = DEPENDENCY_KEYS.get(name)
            if key is None:
                problems.append(f'{files[0]}: imports {name}, which has no package.xml key in '
                                f'DEPENDENCY_KEYS of test/test_packaging.py')
                continue
            needed[tag].add(key)
            if key not in declared[tag]:
                problems.append(f'{files[0]}: imports {name}, but package.xml has no '
                                f'<{tag}>{key}</{tag}>')
        for key in sorted(declared[tag] - needed[tag]):
            problems.append(f'package.xml: <{tag}>{key}</{tag}> is needed by {importers}')
    return problems


def test_package_xml_is_format_3_ament_python():
    root = ElementTree.parse(REPO / 'package.xml').getroot()
    assert root.tag == 'package' and root.get('format') == '3'
    assert root.findtext('name') == PACKAGE
    assert root.findtext('export/build_type') == 'ament_python'


def test_package_xml_declares_exactly_what_the_code_imports():
    assert dependency_problems(REPO) == []


def copy_sources(destination: Path) -> Path:
    """Copy package.xml and the .py files of the checked directories into destination."""
    shutil.copy(REPO / 'package.xml', destination / 'package.xml')
    for directory in RUNTIME_SOURCES + TEST_SOURCES:
        shutil.copytree(REPO / directory, destination / directory, ignore=lambda folder, names: [
            name for name in names
            if name == '__pycache__' or not (name.endswith('.py') or Path(folder, name).is_dir())])
    return destination


def test_dependency_check_names_an_import_added_without_its_dependency(tmp_path):
    root = copy_sources(tmp_path)
    assert dependency_problems(root) == []
    # A library the table does not know, and a test-only library now used at run time.
    (root / 'test' / 'test_added.py').write_text('from requests import get\n')
    (root / 'platoon_ros' / 'added.py').write_text('def f():\n    import hypothesis.strategies\n')
    assert dependency_problems(root) == [
        'platoon_ros/added.py: imports hypothesis, but package.xml has no '
        '<exec_depend>python3-hypothesis</exec_depend>',
        'test/test_added.py: imports requests, which has no package.xml key in DEPENDENCY_KEYS '
        'of test/test_packaging.py',
        'package.xml: <test_depend>python3-hypothesis</test_depend> is needed by nothing only '
        'test/ imports',
    ]


def test_dependency_check_names_a_missing_and_an_unused_declaration(tmp_path):
    root = copy_sources(tmp_path)
    package_xml = root / 'package.xml'
    package_xml.write_text(package_xml.read_text().replace(
        '<exec_depend>launch_ros</exec_depend>', '<exec_depend>python3-requests</exec_depend>'))
    assert dependency_problems(root) == [
        'launch/platoon.launch.py: imports launch_ros, but package.xml has no '
        '<exec_depend>launch_ros</exec_depend>',
        'package.xml: <exec_depend>python3-requests</exec_depend> is needed by no import of '
        'launch/ or platoon_ros/',
    ]


@pytest.mark.skipif(not (REPO / '.git').exists(), reason='not a git checkout')
def test_gitignore_ignores_no_tracked_file():
    ignored = subprocess.run(['git', 'ls-files', '--cached', '--ignored', '--exclude-standard'],
                             cwd=REPO, capture_output=True, text=True, check=True, timeout=60)
    assert ignored.stdout == '', f'.gitignore matches tracked files:\n{ignored.stdout}'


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
    shutil.copytree(EXAMPLE, workspace / 'src' / EXAMPLE.name, ignore=NOT_SOURCES)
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
    """
    Return what ``ros2 run platoon_ros NAME`` can run.

    The package's prefix from the ament index of AMENT_PREFIX_PATH, then the executable files in
    ``<prefix>/lib/platoon_ros``.
    """
    for prefix in prefix_path.split(os.pathsep):
        marker = Path(prefix) / 'share' / 'ament_index' / 'resource_index' / 'packages' / PACKAGE
        if marker.is_file():
            lib_dir = Path(prefix) / 'lib' / PACKAGE
            return {path.name: path for path in sorted(lib_dir.iterdir())
                    if path.is_file() and os.access(path, os.X_OK)}
    raise AssertionError(f'{PACKAGE} is not in the ament index of {prefix_path}')


@pytest.fixture
def installed_group(colcon_prefix, tmp_path):
    """Return a ProcessGroup whose children resolve platoon_ros to the colcon install."""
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
def test_the_example_controller_builds_with_colcon_for_ros2_run(colcon_prefix, tmp_path):
    prefix = colcon_prefix.parent / EXAMPLE.name
    script = prefix / 'lib' / EXAMPLE.name / 'cacc'
    assert script.is_file() and os.access(script, os.X_OK), 'ros2 run platoon_cacc cacc: no script'
    env = installed_env(prefix)
    probe = subprocess.run(
        [sys.executable, '-c', 'import platoon_cacc.cacc_node as m; print(m.__file__)'],
        env=env, capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    assert probe.returncode == 0 and probe.stdout.startswith(str(prefix)), probe.stderr


@pytest.mark.slow
def test_installed_package_is_the_one_imported_and_finds_its_config(
        colcon_prefix, installed_group, tmp_path):
    probe = ('import platoon_ros\n'
             'from platoon_ros.graph.ros_env import config_path\n'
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


@pytest.mark.slow
def test_nodes_start_from_installed_executables_with_overrides_and_remappings(
        colcon_prefix, ros_domain, rclpy_context, tmp_path):
    """
    ``ros2 run platoon_ros <node> --ros-args ...`` as a user types it.

    Against the colcon install.
    """
    from geometry_msgs.msg import AccelStamped
    from platoon_ros.nodes import interfaces as ifc
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_msgs.msg import Float64MultiArray

    env = {**installed_env(colcon_prefix), 'ROS_DOMAIN_ID': str(ros_domain)}
    executables = ros2_run_executables(env['AMENT_PREFIX_PATH'])
    group = ProcessGroup(env, tmp_path / 'nodes')
    node = Node('packaging_probe', context=rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    spin = lambda: executor.spin_once(timeout_sec=0.05)  # noqa: E731
    try:
        models, relayed = [], []
        node.create_subscription(Float64MultiArray, '/car_1/model', models.append, ifc.LATCHED_QOS)
        node.create_subscription(AccelStamped, '/b/relayed', relayed.append, ifc.PERIODIC_QOS)
        vehicle = group.start('vehicle', [
            str(executables['vehicle']), '--ros-args', '-r', '__ns:=/car_1', '-p', 'index:=1',
            '-p', 'gamma:=0.02', '-p', 'beta:=60.0', '-r', 'predecessor_model:=/lead/model'
        ], cwd=tmp_path)
        relay = group.start('relay', [
            str(executables['delay_relay']), '--ros-args', '-p', 'mode:=realtime', '-p',
            'delay_s:=0.05', '-p', 'link_name:=link_a_b', '-r', 'input:=/a/control', '-r',
            'output:=/b/relayed'
        ], cwd=tmp_path)
        group.start('plant', [str(executables['plant']), '--ros-args', '-p', 'vehicle_count:=2',
                              '-p', 'namespace_prefix:=/truck_'], cwd=tmp_path)
        # Namespace and parameter override of the vehicle: its latched model.
        wait_until(lambda: models, 30.0, 'the model of /car_1', step=spin)
        assert list(models[-1].data) == pytest.approx([0.02, 0.463])
        # The plant's parameter override: its topics live under /truck_<k>.
        wait_until(lambda: node.count_publishers('/truck_1/gap') == 1, 30.0,
                   'the plant on /truck_1/gap', step=spin)
        # The relay's remappings: what goes into /a/control comes out of /b/relayed.
        control = node.create_publisher(AccelStamped, '/a/control', ifc.PERIODIC_QOS)
        wait_until(lambda: node.count_subscribers('/a/control') == 1, 30.0,
                   'the relay on /a/control', step=spin)
        msg = AccelStamped()
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.accel.linear.x = 4.25
        control.publish(msg)
        wait_until(lambda: relayed, 10.0, 'the relayed control on /b/relayed', step=spin)
        assert relayed[0].accel.linear.x == 4.25 and relayed[0].header.stamp == msg.header.stamp
        # The vehicle's remapping: a predecessor model on /lead/model with alpha = 2*0.6*60 = 72 >
        # beta = 60 makes it refuse to drive (Theorem 1) and exit 2.
        lead = node.create_publisher(Float64MultiArray, '/lead/model', ifc.LATCHED_QOS)
        lead.publish(Float64MultiArray(data=[0.011, 0.6]))
        wait_until(lambda: not vehicle.running(), 30.0, 'the vehicle to refuse its predecessor',
                   step=spin)
        assert vehicle.popen.returncode == 2 and 'Theorem 1' in vehicle.stderr()
        assert relay.running()
    finally:
        executor.shutdown()
        node.destroy_node()
        group.stop_all()
