"""
Helpers for tests that start child processes: a process group that always cleans up, and polling.

- :class:`ProcessGroup` starts each child in its own session with the run's ROS environment and
  captures its stdout and stderr in files; :meth:`ProcessGroup.stop_all` (called by the
  ``process_group`` fixture at teardown, also when the test failed) stops every child with
  SIGINT, then SIGKILL.
- :func:`wait_until` is the only way tests wait: it polls a condition with a bounded timeout and
  fails naming what it waited for.
- :data:`SPIN_PROBE` is a minimal node built on ``platoon_ros.nodes.spin`` to start as a child;
  :data:`FOREIGN_PUBLISHER` a node outside any run's plan that forges a link's controls.
"""
from collections.abc import Callable, Mapping, Sequence
import itertools
import os
from pathlib import Path
import signal
import subprocess
import sys
import time
from typing import TypeVar

from platoon_ros.graph.launcher import share_niceness

#: How long a child gets to exit after SIGINT before it is killed (s).
STOP_TIMEOUT_S = 5.0
#: How long to wait for a killed child to be reaped (s).
KILL_TIMEOUT_S = 5.0
#: Polling period of :func:`wait_until` when no ``step`` is given (s).
POLL_INTERVAL_S = 0.02
#: The niceness (``nice``) of a test marked ``realtime`` and of its children (test/conftest.py):
#: their wall-clock timing goes before the CPU-bound lockstep runs that the other pytest worker
#: (make test's -n 2) runs beside them. Without root they keep the default. Each child's session
#: gets it too (platoon_ros.graph.launcher.share_niceness).
REALTIME_NICENESS = -10

#: Test node built on ``spin()``: ``python SPIN_PROBE --ros-args -p name:=value`` (its docstring).
SPIN_PROBE = Path(__file__).with_name('spin_probe.py')
#: Test node outside any run's plan that publishes forged controls on a link topic (its docstring).
FOREIGN_PUBLISHER = Path(__file__).with_name('foreign_publisher.py')

T = TypeVar('T')


def wait_until(predicate: Callable[[], T], timeout_s: float, what: str, *,
               step: Callable[[], object] | None = None) -> T:
    """
    Evaluate ``predicate`` until it returns a truthy value, for at most ``timeout_s`` seconds.

    :param predicate: the condition; evaluated at least once.
    :param timeout_s: how long to keep trying (s).
    :param what: what is awaited, for the failure message (``'10 messages on /count'``).
    :param step: called between evaluations instead of sleeping :data:`POLL_INTERVAL_S`, e.g.
        ``lambda: executor.spin_once(timeout_sec=0.02)``; must itself return in bounded time.
    :return: the predicate's first truthy value.
    :raises AssertionError: on timeout, naming ``what``.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() >= deadline:
            raise AssertionError(f'timed out after {timeout_s:g} s waiting for {what}')
        if step is None:
            time.sleep(POLL_INTERVAL_S)
        else:
            step()


class Child:
    """
    A child process of a :class:`ProcessGroup`, with its stdout and stderr in files.

    :param name: unique name in its group; names the output files.
    :param popen: the running process (leader of its own process group).
    :param stdout_path: file that receives the child's stdout.
    :param stderr_path: file that receives the child's stderr.
    """

    def __init__(self, name: str, popen: subprocess.Popen, stdout_path: Path,
                 stderr_path: Path) -> None:
        self.name = name
        self.popen = popen
        self.stdout_path = stdout_path
        self.stderr_path = stderr_path

    @property
    def pid(self) -> int:
        return self.popen.pid

    def running(self) -> bool:
        """Whether the process has not exited yet."""
        return self.popen.poll() is None

    def stdout(self) -> str:
        """Everything the child wrote to stdout so far."""
        return self.stdout_path.read_text(errors='replace')

    def stderr(self) -> str:
        """Everything the child wrote to stderr so far."""
        return self.stderr_path.read_text(errors='replace')

    def output_tail(self, lines: int = 15) -> str:
        """Return the last ``lines`` lines of stdout and of stderr, for assertion messages."""
        def tail(text: str) -> str:
            return '\n'.join(text.splitlines()[-lines:])
        return (f'--- {self.name} stdout ({self.stdout_path}) ---\n{tail(self.stdout())}\n'
                f'--- {self.name} stderr ({self.stderr_path}) ---\n{tail(self.stderr())}')

    def send_signal(self, signum: int) -> None:
        """Send ``signum`` to the child process itself (not its group), as a launcher does."""
        self.popen.send_signal(signum)

    def wait(self, timeout_s: float) -> int:
        """
        Wait at most ``timeout_s`` seconds for the child to exit and return its exit status.

        :raises AssertionError: if it is still running then, with the tail of its output.
        """
        try:
            return self.popen.wait(timeout_s)
        except subprocess.TimeoutExpired:
            raise AssertionError(
                f'{self.name} (pid {self.pid}) still running after {timeout_s:g} s\n'
                f'{self.output_tail()}') from None


class ProcessGroup:
    """
    Child processes of one test, each in its own session, all stopped by :meth:`stop_all`.

    :param env: environment of every child, usually ``ros_environment(domain_id)``; ROS_LOG_DIR
        is pointed into ``log_dir`` so that rcl's log files stay out of ``~/.ros``.
    :param log_dir: directory for the children's output files (created); also their default
        working directory.
    """

    def __init__(self, env: Mapping[str, str], log_dir: Path) -> None:
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = {**env, 'ROS_LOG_DIR': str(self.log_dir / 'ros_log')}
        self.children: dict[str, Child] = {}
        #: Names of the children that had to be killed because they ignored SIGINT.
        self.killed: list[str] = []

    def start(self, name: str, argv: Sequence[str], *, env: Mapping[str, str] | None = None,
              cwd: Path | None = None) -> Child:
        """
        Start ``argv`` as child ``name`` in a new session; stdin is /dev/null.

        :param name: name of the child in this group (a file name stem); the name of a child that
            has exited gets a numbered suffix (``name.2``, a test rerun in a module-scoped group).
        :param argv: program and arguments.
        :param env: variables to set on top of the group's environment; None unsets one.
        :param cwd: working directory; :attr:`log_dir` by default.
        """
        environment = {
            key: value
            for key, value in {
                **self.env,
                **(env or {})
            }.items() if value is not None
        }
        if name in self.children:
            if self.children[name].running():
                raise ValueError(f'a child named {name!r} is still running in this group')
            name = next(f'{name}.{i}' for i in itertools.count(2)
                        if f'{name}.{i}' not in self.children)
        stdout_path = self.log_dir / f'{name}.stdout'
        stderr_path = self.log_dir / f'{name}.stderr'
        with open(stdout_path, 'wb') as stdout, open(stderr_path, 'wb') as stderr:
            popen = subprocess.Popen(
                list(argv), stdin=subprocess.DEVNULL, stdout=stdout, stderr=stderr,
                env=environment, cwd=cwd or self.log_dir,
                start_new_session=True, preexec_fn=default_sigint)
        share_niceness(popen.pid)  # a realtime test's niceness, in the child's new session
        child = Child(name, popen, stdout_path, stderr_path)
        self.children[name] = child
        return child

    def start_python(self, name: str, *args: str, env: Mapping[str, str] | None = None) -> Child:
        """Start ``python *args`` with this interpreter (the venv's) as child ``name``."""
        return self.start(name, [sys.executable, *args], env=env)

    def stop(self, child: Child, timeout_s: float = STOP_TIMEOUT_S) -> int:
        """Stop one child like :meth:`stop_all` does and return its exit status."""
        self._stop([child], timeout_s)
        return child.popen.returncode

    def stop_all(self, timeout_s: float = STOP_TIMEOUT_S) -> None:
        """
        Stop every child that is still running.

        SIGINT to each child's process group, up to ``timeout_s`` seconds for all of them to exit,
        then SIGKILL to those groups (which also ends any grandchild left in a group) and reap.
        Children killed after ignoring SIGINT are added to :attr:`killed`.
        """
        self._stop(list(self.children.values()), timeout_s)

    def _stop(self, children: list[Child], timeout_s: float) -> None:
        running = [child for child in children if child.running()]
        for child in running:
            _signal_group(child.pid, signal.SIGINT)
        deadline = time.monotonic() + timeout_s
        for child in running:
            try:
                child.popen.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                self.killed.append(child.name)
        for child in running:
            _signal_group(child.pid, signal.SIGKILL)
            try:
                child.popen.wait(KILL_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                # Unkillable (uninterruptible sleep): nothing more a test can do.
                pass


def session_niceness(pid: int) -> int | None:
    """
    Return the niceness of the session (Linux autogroup) of process ``pid``.

    From ``/proc/<pid>/autogroup`` (``/autogroup-7 nice -10``); None without autogroups.
    """
    path = Path(f'/proc/{pid}/autogroup')
    return int(path.read_text().split()[-1]) if path.is_file() else None


def default_sigint() -> None:
    """
    In the child before exec: SIGINT does its default again (Ctrl-C, a test's SIGINT).

    A pytest started in the background of a shell (``cmd &``) inherits SIGINT ignored, and so would
    every child; Python then installs no KeyboardInterrupt handler.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _signal_group(pgid: int, signum: int) -> None:
    """Send ``signum`` to process group ``pgid``, which may have no member any more."""
    try:
        os.killpg(pgid, signum)
    except ProcessLookupError:
        pass
