"""
Starting a node plan as OS processes over real DDS, and always stopping them.

This project's stand-in for ``ros2 launch`` (not installable here): each node runs as
``python -m <module> --ros-args -r __node:=... -r __ns:=... --params-file ... -r from:=to``, in its
own session so that its whole process group can be signalled, with stdout and stderr in
``<run_dir>/logs/<node>.log``; or the plan goes into containers (platoon_ros.nodes.composed, like
ROS component containers), each a process holding several nodes: ``container_<i>`` with its share
of the plan in ``<run_dir>/container_<i>.json`` (``composed`` and ``plan.json`` for one).
:meth:`Launcher.stop` sends SIGINT, waits, then SIGTERM, then SIGKILLs what is left (a bounded
escalation, as ``ros2 launch``'s); it runs on every exit path
(a context manager), also on Ctrl-C and on failure. A recorder is started before the plan's nodes
and stopped after them, so that it misses nothing of the run.

Each session gets the niceness of ``platoon run`` (:func:`share_niceness`): Linux shares the CPU
out between sessions (autogroups) before it weighs the niceness of processes, and a new session
starts at 0, so without it ``nice -n -10 platoon run`` would not raise its nodes over the processes
of other sessions.
"""

from dataclasses import asdict
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from platoon_ros.graph import interrupts
from platoon_ros.graph.discovery import CLIENT_VARIABLES
from platoon_ros.graph.plan import (container_names, container_plans, node_process_name,
                                    SUPER_CLIENTS)

#: The file in the run directory with each process's command line, the run's ROS domain and its
#: discovery (the variables of DISCOVERY_VARIABLES that its nodes have) (JSON).
COMMANDS_FILE = 'commands.json'
DISCOVERY_VARIABLES = (*CLIENT_VARIABLES, 'ROS_AUTOMATIC_DISCOVERY_RANGE')
#: How long a node gets to exit after SIGINT before it is killed (s), and how much longer the
#: processes get for each one of them (a hundred exiting at once on 2 cores take their time; a
#: process killed inside Fast DDS's shared-memory transport can leave a port locked for others).
STOP_TIMEOUT_S = 5.0
STOP_PER_PROCESS_S = 0.1
#: How long the processes still there get after SIGTERM, and after SIGKILL (s).
TERM_TIMEOUT_S = 2.0
#: How long the recorder gets to finish its bag after SIGINT before it is killed (s): it writes the
#: last chunk, each file's summary and metadata.yaml.
RECORDER_STOP_TIMEOUT_S = 20.0


class RunError(RuntimeError):
    """A run that could not start or did not end as expected; the message names the node."""


class Launcher:
    """One OS process per node of ``plan``, or the plan in ``containers`` processes."""

    def __init__(self, plan, env, run_dir, containers=0, recorder=None, super_env=None):
        """
        Prepare the run's processes; :meth:`start` starts them.

        :param plan: list of :class:`~platoon_ros.graph.plan.NodeSpec`.
        :param env: environment of the children (platoon_ros.graph.ros_env.ros_environment).
        :param run_dir: directory for parameter files and logs.
        :param containers: 0: one process per node; N: the plan in N processes
            (platoon_ros.graph.plan.container_plans, platoon_ros.nodes.composed).
        :param recorder: a recorder's NodeSpec (platoon_ros.graph.plan.recorder_spec), run in a
            process of its own (also in containers) named ``recorder``: started first, stopped
            last.
        :param super_env: the environment of the processes that look at the whole graph (the
            recorder, the plant's; a discovery server's super clients,
            platoon_ros.graph.discovery); None: ``env``.
        """
        self.plan = plan
        self.env = dict(env)
        self.super_env = dict(env if super_env is None else super_env)
        self.run_dir = Path(run_dir)
        self.containers = containers
        self.recorder = recorder
        self.processes = {}
        self.commands = {}  # process name -> its command line
        self._peak_mib = {}
        self._pss_mib = {}
        self._logs = []

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc):
        self.stop()
        return False

    @property
    def composed(self):
        """Whether the nodes share processes (containers)."""
        return self.containers > 0

    def _spawn(self, name, command, env=None):
        """Start ``command`` as process ``name`` (in ``env``, by default the run's)."""
        env = self.env if env is None else env
        log_dir = self.run_dir / 'logs'
        log_dir.mkdir(parents=True, exist_ok=True)
        log = open(log_dir / f'{name}.log', 'wb')
        self._logs.append(log)
        self.commands[name] = command
        self.processes[name] = subprocess.Popen(
            command,
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
        share_niceness(self.processes[name].pid)

    def start(self):
        """
        Write the parameter files and start every process, the recorder first.

        Then write :data:`COMMANDS_FILE` (each process's command line and the ROS domain, for
        ``platoon rejoin``).
        """
        self.run_dir.mkdir(parents=True, exist_ok=True)
        if self.recorder is not None:
            self._spawn_node(self.recorder)
        started = [spec for spec in self.plan if not spec.external]  # platoon_ros.graph.external
        if self.composed:
            for name, specs in container_names(container_plans(started, self.containers)):
                plan_file = self.run_dir / (f'{name}.json' if self.containers > 1 else 'plan.json')
                plan_file.write_text(json.dumps([asdict(spec) for spec in specs], indent=1))
                self._spawn(
                    name,
                    [sys.executable, '-m', 'platoon_ros.nodes.composed', str(plan_file)],
                    self._env_of(specs),
                )
        else:
            for spec in started:
                self._spawn_node(spec)
        self._write_commands()

    def _write_commands(self):
        (self.run_dir / COMMANDS_FILE).write_text(
            json.dumps(
                {
                    'domain_id': int(self.env['ROS_DOMAIN_ID']),
                    'composed': self.composed,
                    'containers': self.containers,
                    'discovery': {k: self.env[k] for k in DISCOVERY_VARIABLES if k in self.env},
                    'nodes': self.commands,
                },
                indent=1,
            )
        )

    def _env_of(self, specs):
        """
        Return the environment of a process holding ``specs``.

        A super client's if one of them looks at the whole graph
        (platoon_ros.graph.plan.SUPER_CLIENTS).
        """
        return (
            self.super_env if any(spec.executable in SUPER_CLIENTS for spec in specs) else self.env
        )

    def _spawn_node(self, spec):
        """
        Start one node as ``python -m <module> --ros-args ...``.

        Named by its fully qualified name.
        """
        params_file = self.write_params(spec)
        self._spawn(
            params_file.stem,
            [sys.executable, '-m', spec.module] + spec.ros_arguments(params_file),
            self._env_of([spec]),
        )

    def write_params(self, spec):
        """Write the parameter file of node ``spec`` (``params/<fqn, dotted>.yaml``); its path."""
        params_dir = self.run_dir / 'params'
        params_dir.mkdir(parents=True, exist_ok=True)
        params_file = params_dir / f'{node_process_name(spec)}.yaml'
        params_file.write_text(spec.params_yaml())
        return params_file

    def spawn(self, name, command):
        """
        Start ``command`` (a list) as process ``name`` of the run.

        Stopped with the others (an external vehicle's node, platoon_ros.graph.external).
        """
        self._spawn(name, list(command))
        self._write_commands()

    @property
    def plant_name(self):
        """Return the name of the process the plant runs in."""
        return self.process_of('/plant')

    def process_of(self, fqn):
        """Return the name of the process that holds the node ``fqn``."""
        if not self.composed:
            return fqn.strip('/').replace('/', '.')
        for name, specs in container_names(container_plans(self.plan, self.containers)):
            if any(spec.fqn == fqn for spec in specs):
                return name
        raise KeyError(fqn)

    def sample_memory(self, proportional=True):
        """
        Read the peak resident memory and the proportional set size of each running process.

        VmHWM, and Pss (shared pages divided among the processes that map them), for
        :meth:`resident_mib` and :meth:`proportional_mib`.

        :param proportional: also read Pss. VmHWM (/proc/PID/status) is a high-water mark the
            kernel keeps and cheap to read; Pss (/proc/PID/smaps_rollup) makes the kernel walk
            every mapping of the process, about 2 ms of CPU per process on a 2-core machine, while
            the run's nodes wait for that CPU: read it less often.
        """
        for name, proc in self.processes.items():
            if proc.poll() is not None:
                continue
            try:
                peak_mib = _proc_kib(f'/proc/{proc.pid}/status', 'VmHWM') / 1024.0
                pss_mib = (_proc_kib(f'/proc/{proc.pid}/smaps_rollup', 'Pss') / 1024.0
                           if proportional else 0.0)
            except (OSError, KeyError, ValueError):
                continue  # it exited meanwhile
            self._peak_mib[name] = max(peak_mib, self._peak_mib.get(name, 0.0))
            self._pss_mib[name] = max(pss_mib, self._pss_mib.get(name, 0.0))

    def proportional_mib(self):
        """
        Return the largest proportional set size (MiB) :meth:`sample_memory` saw.

        By process name.
        """
        return dict(self._pss_mib)

    def resident_mib(self):
        """
        Return the largest peak resident memory (MiB) :meth:`sample_memory` saw.

        By process name.
        """
        return dict(self._peak_mib)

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
            long; e.g. the run monitor's :meth:`~platoon_ros.graph.monitor.RunMonitor.watch`,
            which may raise :class:`RunError` to stop the run).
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
            interrupts.raise_pending()
        return proc.returncode

    def stop(self):
        """
        Stop every process: SIGINT to its process group, SIGTERM after STOP_TIMEOUT_S, SIGKILL.

        The recorder only once the others are gone, with RECORDER_STOP_TIMEOUT_S to finish its bag.
        """
        recorder = self.processes.get('recorder') if self.recorder is not None else None
        others = [proc for proc in self.processes.values() if proc is not recorder]
        _stop(others, STOP_TIMEOUT_S + STOP_PER_PROCESS_S * len(others))
        if recorder is not None:
            _stop([recorder], RECORDER_STOP_TIMEOUT_S)
        for log in self._logs:
            log.close()
        self._logs = []

    def exit_codes(self):
        """Exit status of every process (None while running)."""
        return {name: proc.poll() for name, proc in self.processes.items()}


def _stop(processes, timeout_s):
    """
    Stop the processes as ``ros2 launch`` does, in bounded time; never raises.

    SIGINT to each process group, up to ``timeout_s`` for all to exit, then SIGTERM and up to
    :data:`TERM_TIMEOUT_S`, then SIGKILL (and up to :data:`TERM_TIMEOUT_S` for the kernel to reap
    them). At most ``timeout_s + 2 * TERM_TIMEOUT_S`` in all.
    """
    for signum, wait_s in ((signal.SIGINT, timeout_s), (signal.SIGTERM, TERM_TIMEOUT_S),
                           (signal.SIGKILL, TERM_TIMEOUT_S)):
        for proc in processes:
            if proc.poll() is None:
                _signal_group(proc, signum)
        deadline = time.monotonic() + wait_s
        for proc in processes:
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        if all(proc.poll() is not None for proc in processes):
            break
    for proc in processes:
        _signal_group(proc, signal.SIGKILL)  # children the node may have left in its group


def share_niceness(pid):
    """
    Give the session that process ``pid`` leads the niceness of the calling thread.

    With ``kernel.sched_autogroup_enabled`` Linux first shares the CPU out equally between sessions
    (each an autogroup, with a niceness of its own that starts at 0), then between the processes of
    a session by their niceness. A process started in a session of its own at niceness -10 thus
    gets no more CPU than one at 0 in another session, unless its session is at -10 as well.
    Nothing to do at niceness 0; no effect without autogroups (no ``/proc/<pid>/autogroup``) or
    once ``pid`` has exited.

    :return: whether the session's niceness was set.
    """
    niceness = os.getpriority(os.PRIO_PROCESS, 0)
    if niceness == 0:
        return False
    try:
        with open(f'/proc/{pid}/autogroup', 'w') as f:
            f.write(str(niceness))
    except (FileNotFoundError, ProcessLookupError):
        return False
    return True


def processes_whose_command(matches):
    """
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


def _proc_kib(path, field):
    """Return a ``field: <n> kB`` line of a /proc file, in KiB."""
    with open(path) as f:
        for line in f:
            if line.startswith(field + ':'):
                return int(line.split()[1])
    raise KeyError(field)


def _signal_group(proc, signum):
    try:
        os.killpg(proc.pid, signum)
    except ProcessLookupError:
        pass
