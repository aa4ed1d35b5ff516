"""
Starting a node plan as OS processes over real DDS, and always stopping them.

This project's stand-in for ``ros2 launch`` (not installable here): each node runs as
``python -m <module> --ros-args -r __node:=... -r __ns:=... --params-file ... -r from:=to``, in its
own session so that its whole process group can be signalled, with stdout and stderr in
``<run_dir>/logs/<node>.log``. :meth:`Launcher.stop` sends SIGINT, waits, then SIGKILLs what is
left; it runs on every exit path (a context manager), also on Ctrl-C and on failure. A recorder is
started before the plan's nodes and stopped after them, so that it misses nothing of the run.
"""
from dataclasses import asdict
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

#: The file in the run directory with each process's command line and the run's ROS domain (JSON).
COMMANDS_FILE = 'commands.json'
#: How long a node gets to exit after SIGINT before it is killed (s).
STOP_TIMEOUT_S = 5.0
#: How long the recorder gets to finish its bag after SIGINT before it is killed (s): it writes the
#: last chunk, each file's summary and metadata.yaml.
RECORDER_STOP_TIMEOUT_S = 20.0


class RunError(RuntimeError):
    """A run that could not start or did not end as expected; the message names the node."""


class Launcher:
    """One OS process per node of ``plan`` (or one for all with ``composed``)."""

    def __init__(self, plan, env, run_dir, composed=False, recorder=None):
        """
        Create the launcher.

        :param plan: list of :class:`~platoon_ros.cli.plan.NodeSpec`.
        :param env: environment of the children (platoon_ros.cli.ros_env.ros_environment).
        :param run_dir: directory for parameter files and logs.
        :param composed: run every node in one process (platoon_ros.nodes.composed).
        :param recorder: a recorder's NodeSpec (platoon_ros.cli.plan.recorder_spec), run in a
            process of its own (also with ``composed``) named ``recorder``: started first, stopped
            last.
        """
        self.plan = plan
        self.env = dict(env)
        self.run_dir = Path(run_dir)
        self.composed = composed
        self.recorder = recorder
        self.processes = {}
        self.commands = {}  # process name -> its command line
        self._logs = []

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.stop()
        return False

    def _spawn(self, name, command):
        log_dir = self.run_dir / 'logs'
        log_dir.mkdir(parents=True, exist_ok=True)
        log = open(log_dir / f'{name}.log', 'wb')
        self._logs.append(log)
        self.commands[name] = command
        self.processes[name] = subprocess.Popen(command, env=self.env, stdout=log,
                                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                                start_new_session=True)

    def start(self):
        """
        Write the parameter files and start every process, the recorder first.

        Then write :data:`COMMANDS_FILE` (each process's command line and the ROS domain, for
        ``platoon rejoin``).
        """
        self.run_dir.mkdir(parents=True, exist_ok=True)
        if self.recorder is not None:
            self._spawn_node(self.recorder)
        if self.composed:
            plan_file = self.run_dir / 'plan.json'
            started = [asdict(spec) for spec in self.plan if not spec.external]
            plan_file.write_text(json.dumps(started, indent=1))
            self._spawn('composed',
                        [sys.executable, '-m', 'platoon_ros.nodes.composed',
                         str(plan_file)])
        else:
            for spec in self.plan:
                if not spec.external:
                    self._spawn_node(spec)
        self._write_commands()

    def _write_commands(self):
        (self.run_dir / COMMANDS_FILE).write_text(
            json.dumps(
                {
                    'domain_id': int(self.env['ROS_DOMAIN_ID']),
                    'composed': self.composed,
                    'nodes': self.commands
                }, indent=1))

    def _spawn_node(self, spec):
        """
        Start one node as ``python -m <module> --ros-args ...``.

        Named by its fully qualified name.
        """
        params_file = self.write_params(spec)
        self._spawn(params_file.stem,
                    [sys.executable, '-m', spec.module] + spec.ros_arguments(params_file))

    def write_params(self, spec):
        """Write the parameter file of node ``spec`` (``params/<fqn, dotted>.yaml``); its path."""
        params_dir = self.run_dir / 'params'
        params_dir.mkdir(parents=True, exist_ok=True)
        params_file = params_dir / f"{spec.fqn.strip('/').replace('/', '.')}.yaml"
        params_file.write_text(spec.params_yaml())
        return params_file

    def spawn(self, name, command):
        """
        Start ``command`` (a list) as process ``name`` of the run.

        Stopped with the others (an external vehicle's node, platoon_ros.cli.external).
        """
        self._spawn(name, list(command))
        self._write_commands()

    @property
    def plant_name(self):
        """Return the name of the process the plant runs in."""
        return 'composed' if self.composed else 'plant'

    def log_tail(self, name, lines=15):
        """Return the last lines of a process's log."""
        path = self.run_dir / 'logs' / f'{name}.log'
        text = path.read_text(errors='replace') if path.exists() else ''
        return '\n'.join(text.splitlines()[-lines:])

    def check_alive(self, except_for=()):
        """Raise :class:`RunError` if a process other than ``except_for`` has exited."""
        for name, proc in self.processes.items():
            if name not in except_for and proc.poll() is not None:
                raise RunError(
                    f'node {name} exited early with status '
                    f'{proc.returncode}:\n{self.log_tail(name)}'
                )

    def wait(self, name, timeout_s, poll_s=0.05, tolerated=(), step=None):
        """
        Wait until process ``name`` exits, failing if another one exits first.

        Unless it is one of ``tolerated`` (said once on stderr: the run goes on without it);
        returns its status.

        :param step: called with ``poll_s`` between checks instead of sleeping (it takes about that
            long; e.g. the run monitor's :meth:`~platoon_ros.cli.run.RunMonitor.watch`, which may
            raise :class:`RunError` to stop the run).
        """
        deadline = time.monotonic() + timeout_s
        proc = self.processes[name]
        gone = set()
        while proc.poll() is None:
            for other in tolerated:
                if other not in gone and self.processes[other].poll() is not None:
                    gone.add(other)
                    print(
                        f'platoon run: warning: node {other} exited with status '
                        f'{self.processes[other].returncode}; the run goes on without it',
                        file=sys.stderr)
            self.check_alive(except_for=(name, *gone))
            if time.monotonic() > deadline:
                raise RunError(
                    f'the run did not end within {timeout_s:g} s; last lines of {name}:\n'
                    f'{self.log_tail(name)}')
            (step or time.sleep)(poll_s)
        return proc.returncode

    def stop(self):
        """
        Stop every process: SIGINT to its process group, then SIGKILL after STOP_TIMEOUT_S.

        The recorder only once the others are gone, with RECORDER_STOP_TIMEOUT_S to finish its bag.
        """
        recorder = self.processes.get('recorder') if self.recorder is not None else None
        _stop([proc for proc in self.processes.values() if proc is not recorder], STOP_TIMEOUT_S)
        if recorder is not None:
            _stop([recorder], RECORDER_STOP_TIMEOUT_S)
        for log in self._logs:
            log.close()
        self._logs = []

    def exit_codes(self):
        """Exit status of every process (None while running)."""
        return {name: proc.poll() for name, proc in self.processes.items()}


def _stop(processes, timeout_s):
    """SIGINT to each process group, up to ``timeout_s`` for all to exit, then SIGKILL."""
    for proc in processes:
        if proc.poll() is None:
            _signal_group(proc, signal.SIGINT)
    deadline = time.monotonic() + timeout_s
    for proc in processes:
        try:
            proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            pass
    for proc in processes:
        if proc.poll() is None:
            _signal_group(proc, signal.SIGKILL)
            proc.wait(timeout=STOP_TIMEOUT_S)
        else:
            _signal_group(proc, signal.SIGKILL)  # children the node may have left in its group


def processes_whose_command(matches):
    """
    Return the PIDs of the processes whose command line ``matches(args)``.

    Return the PIDs of the processes whose command line ``matches(args)``.

    PIDs of the processes whose command line (a list of arguments) ``matches(args)`` (from /proc; a
    zombie's is empty).
    """
    pids = []
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/cmdline', 'rb') as f:
                args = f.read().decode(errors='replace').split('\0')
        except OSError:
            continue
        if matches(args):
            pids.append(int(entry))
    return pids


def _signal_group(proc, signum):
    try:
        os.killpg(proc.pid, signum)
    except ProcessLookupError:
        pass
