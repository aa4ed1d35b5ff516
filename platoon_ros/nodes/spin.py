"""
How every platoon_ros node spins, ends its run, and parses its command line.

Every node's ``main`` follows ``demo_nodes_py``, with the start-up and shutdown cases in one place,
:func:`run_nodes`::

    def main(args=None):
        parse_node_args(__doc__, args)   # --help exits here, before rclpy.init
        rclpy.init(args=args)
        sys.exit(run_nodes(lambda nodes: nodes.append(VehicleNode()), bad_input=ParameterError))

:func:`spin` returns (it does not raise) on SIGINT, on SIGTERM, on :func:`request_shutdown`
and on any other shutdown of the node's context.

Executor
    :func:`spin` drives ``rclpy.experimental.EventsExecutor`` with ``spin_until_future_complete``
    on a future that never completes, ``timeout_sec=SPIN_PERIOD_S``, in a loop: each call runs
    every event of that time. ``EventsExecutor.spin()`` itself is unusable in rclpy 7.1.5 (wheel
    ros-jazzy-rclpy 7.1.6): it busy-loops at 100 % of a core, fires no timer and ignores SIGTERM
    (the process had to be killed). Driven by ``spin_once`` (one event per call), in a separate
    process on loopback Fast DDS, it works and beats ``SingleThreadedExecutor``; the same probe
    for both on the 2-core dev machine gave:

    ================================  ===================  ========================
    measured in the node's process    EventsExecutor       SingleThreadedExecutor
    ================================  ===================  ========================
    ping -> pong round trip, median   0.64-0.87 ms         0.78-1.36 ms
    2000 pings at 1 kHz echoed        2000/2000            2000/2000
    50 Hz timer period (std. dev.)    20.00 ms (0.1-0.5)   20.00 ms (0.2-0.8)
    CPU at 100 Hz pings + 50 Hz       7 % of a core        13-15 % of a core
    CPU idle (one 50 Hz timer)        2-2.5 %              4.5-5 %
    sim-time timer, /clock at 10x     200/200, stop with   200/200, stop with
                                      /clock               /clock
    exit after SIGINT / SIGTERM       0.16-0.22 s          0.16-0.47 s
    ================================  ===================  ========================

    So EventsExecutor is the default; pass ``executor=`` to use another one. Running the events
    of ``SPIN_PERIOD_S`` per call instead of one per ``spin_once`` spares a return to Python and
    rclpy's checks of the context per event: the graph's bare probe (bench/graph_probe.py
    ``--spin``) took 0.28 ms per period composed instead of 0.36-0.42 ms, and 1.9-2.4 ms instead
    of 2.5-2.7 ms with one process per node; it delivers every message and fires timers on time
    as ``spin_once`` did (test/nodes/test_spin.py).

    Difference to know: when a signal interrupts a callback (see below), EventsExecutor logs the
    unwinding exception at FATAL ("Exception in 'timers' callback") before :func:`spin` returns;
    SingleThreadedExecutor stays silent. Exceptions that callbacks raise propagate out of
    :func:`spin` with both executors.

Signals
    ``rclpy.init`` on the default context installs rclpy's C signal handlers for SIGINT and
    SIGTERM (``SignalHandlerOptions.ALL``; other contexts get ``NO``). On either signal they
    shut every context down from rclpy's own thread, which wakes a waiting executor
    (the executor then raises ``ExternalShutdownException``), and then call the handler that
    was installed before them unless it is SIG_DFL or SIG_IGN. For SIGINT that is Python's
    handler (KeyboardInterrupt in the main thread); for SIGTERM it is SIG_DFL, so nothing
    happens in Python: a callback that is blocked waiting (``Event.wait``, ``time.sleep``, a
    synchronous service call) keeps the process alive for good (measured: still running 2.5 s
    after SIGTERM with either executor, and after SIGINT too when the process was started with
    SIGINT ignored, as a shell does for background jobs).

    While :func:`spin` runs in the main thread it therefore puts a Python handler for both
    signals underneath rclpy's: rclpy's handlers are uninstalled, the Python handlers installed,
    and rclpy's installed again with the same options, so that they chain to the Python ones.
    A signal is only recorded: the loop sees it after the current call (at most
    :data:`SPIN_PERIOD_S`) and returns, rclpy having shut the context down meanwhile. No
    exception is raised through the executor: one that unwinds a callback run by
    EventsExecutor can leave the node's handle in use, and ``destroy_node`` then busy-waits
    forever (seen here: a vehicle node at 60 % of a core hours after SIGINT, in
    ``destroy_when_not_in_use``). Only if :func:`spin` is still running
    :data:`ESCALATE_AFTER_S` after the first signal, because a callback is blocked, the signal
    is sent again and this time raises in the main thread, which interrupts the wait and
    unwinds the callback. Blocking inside C code that never returns to Python cannot be
    interrupted this way. In another thread (tests), :func:`spin` touches no signal handler.
    A plain :func:`spin` restores the previous handlers before it returns.

    :func:`run_nodes`, a node process's main loop, installs the same handlers before it builds
    the nodes, without rclpy's above them (``SignalHandlerOptions.NO``: a signal does not shut the
    context down under a running callback or a relay's delivery thread, which then failed with
    "publisher's context is invalid"; the process's ordered shutdown does it once the spin has
    returned), and keeps them until the process exits: a terminal's Ctrl-C reaches every process
    of its group and ``ros2 launch`` forwards a second SIGINT to each child milliseconds later,
    and neither may interrupt the construction of a node or ``destroy_node`` (which raised
    KeyboardInterrupt there before). Two SIGINTs 10 ms apart end every node executable with
    exit status 0 and no traceback, while it starts and while it runs
    (test/nodes/test_node_shutdown.py). A signal before ``main`` reaches :func:`run_nodes`
    (while Python imports the modules) still ends the process the default way.
"""
import argparse
from collections.abc import Callable, Iterable, Sequence
import os
import signal
import sys
import threading

from platoon_ros.help_text import plain
from platoon_ros.nodes import shutdown
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rclpy.utilities import remove_ros_args

#: Length of one executor call (s): bounds how late :func:`spin` notices a signal or a shutdown
#: that does not wake the executor.
SPIN_PERIOD_S = 0.1
#: How long after a signal :func:`spin` may still be running before the signal is re-sent to
#: interrupt a blocked callback (s).
ESCALATE_AFTER_S = 1.0

_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class _SignalReceived(BaseException):
    """
    Raised in the main thread by SIGINT or SIGTERM while :func:`spin` runs.

    A BaseException, like KeyboardInterrupt, so that ``except Exception`` in a callback does not
    swallow it.
    """


class _SpinSignalHandlers:
    """
    Python handlers for SIGINT and SIGTERM chained under rclpy's.

    :attr:`received` lists the signals received while installed: each one only asks the run to
    end (rclpy's handler shuts the context down), so a second signal right after the first (a
    terminal's Ctrl-C to the process group, then ``ros2 launch`` forwarding its own) is recorded
    like the first. While :meth:`spinning`, the first signal arms the escalation: if the spin is
    still running :data:`ESCALATE_AFTER_S` later, the signal is re-sent and that one raises
    :class:`_SignalReceived` in the main thread. Nothing raises outside a spin.
    """

    def __init__(self, rclpy_options: SignalHandlerOptions | None = None) -> None:
        """
        Prepare the handlers.

        :param rclpy_options: rclpy's handlers to chain over them; None: those installed now.
            ``SignalHandlerOptions.NO`` (:func:`run_nodes`): none, so a signal does not shut the
            context down under the nodes; the spin returns and the process's ordered shutdown
            does it.
        """
        self.received: list[int] = []
        self._spinning = False
        self._raise_next = False
        self._escalation: threading.Timer | None = None
        self._previous: dict[int, object] = {}
        self._rclpy_options = (rclpy.signals.get_current_signal_handlers_options()
                               if rclpy_options is None else rclpy_options)

    def install(self) -> None:
        """Put the Python handlers under rclpy's (see the module docstring)."""
        rclpy.signals.uninstall_signal_handlers()
        for signum in _SIGNALS:
            self._previous[signum] = signal.signal(signum, self._handle)
        rclpy.signals.install_signal_handlers(self._rclpy_options)

    def restore(self) -> None:
        """Reinstate the Python handlers that were there before :meth:`install`."""
        self.stop_spinning()
        rclpy.signals.uninstall_signal_handlers()
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        rclpy.signals.install_signal_handlers(self._rclpy_options)

    def start_spinning(self) -> None:
        """From now on a signal arms the escalation (a callback may block the spin)."""
        self._spinning = True
        if self.received:
            self._arm(self.received[0])

    def stop_spinning(self) -> None:
        """Return the spin is over: no escalation, signals are only recorded."""
        self._spinning = False
        self._raise_next = False
        if self._escalation is not None:
            self._escalation.cancel()
            self._escalation = None

    def _handle(self, signum: int, frame) -> None:
        self.received.append(signum)
        if self._raise_next:
            self._raise_next = False
            raise _SignalReceived(signum)
        if self._spinning:
            self._arm(signum)

    def _arm(self, signum: int) -> None:
        if self._escalation is None:
            self._escalation = threading.Timer(ESCALATE_AFTER_S, self._escalate, args=(signum,))
            self._escalation.daemon = True
            self._escalation.start()

    def _escalate(self, signum: int) -> None:
        if self._spinning:
            self._raise_next = True
            signal.pthread_kill(threading.main_thread().ident, signum)


#: The handlers :func:`run_nodes` installed for the whole life of the process's nodes, if any:
#: :func:`spin` then uses them instead of installing its own.
_process_handlers: _SpinSignalHandlers | None = None


def spin(node_or_nodes: Node | Iterable[Node], executor: Executor | None = None) -> None:
    """
    Execute the nodes' callbacks until shutdown; return on SIGINT, SIGTERM or shutdown.

    Returns at most about :data:`SPIN_PERIOD_S` after the nodes' context is shut down (a
    signal, :func:`request_shutdown`, ``rclpy.shutdown``), also when no message ever arrives
    or a callback is blocked waiting (see the module docstring). Exceptions raised by
    callbacks propagate. The nodes are removed from the executor before returning; the caller
    still destroys them and shuts rclpy down.

    :param node_or_nodes: one node, or several nodes that share one context.
    :param executor: the executor to use; by default a new ``EventsExecutor`` on the nodes'
        context, shut down before returning.
    :raises ValueError: if no node is given or the nodes have different contexts.
    """
    nodes = [node_or_nodes] if isinstance(node_or_nodes, Node) else list(node_or_nodes)
    if not nodes:
        raise ValueError('spin() needs at least one node')
    context = nodes[0].context
    if any(node.context is not context for node in nodes):
        raise ValueError('spin() needs nodes that share one context')
    own_executor = executor is None
    if own_executor:
        executor = EventsExecutor(context=context)
    in_main_thread = threading.current_thread() is threading.main_thread()
    handlers = _process_handlers if in_main_thread else None
    own_handlers = in_main_thread and handlers is None
    if own_handlers:
        handlers = _SpinSignalHandlers()
    try:
        for node in nodes:
            executor.add_node(node)
        try:
            if own_handlers:
                handlers.install()
            if handlers:
                handlers.start_spinning()
            # Every event of SPIN_PERIOD_S in one call (a future that never completes); it raises
            # ExternalShutdownException once the context is shut down, with EventsExecutor and
            # SingleThreadedExecutor alike.
            never = Future()
            while not (handlers and handlers.received):
                try:
                    executor.spin_until_future_complete(never, timeout_sec=SPIN_PERIOD_S)
                except RCLError:
                    # A shutdown from rclpy's signal thread between context.ok() and the wait
                    # makes SingleThreadedExecutor fail to build its wait set: that is the
                    # shutdown.
                    if context.ok():
                        raise
        finally:
            if own_handlers:
                handlers.restore()
            elif handlers:
                handlers.stop_spinning()
    except (_SignalReceived, KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for node in nodes:
            executor.remove_node(node)
        if own_executor:
            executor.shutdown()


def run_nodes(build: Callable[[list[Node]], None], bad_input: type[Exception] | tuple = ()) -> int:
    """
    Build a process's nodes, spin them until shutdown, then shut down in order, in bounded time.

    The process's main loop (call it once, from ``main``, after ``rclpy.init``): from its call on,
    SIGINT and SIGTERM only ask the run to end, during start-up, the spin and the cleanup alike,
    and its handlers stay installed until the process exits, so that a second signal right after
    the first (``ros2 launch`` forwarding the terminal's Ctrl-C) interrupts neither the nodes'
    construction nor ``destroy_node``: the process exits with its status, without a traceback; it
    returns with both signals ignored (Python's finalization would otherwise put their default
    action back). A signal during start-up is a clean exit: the nodes built so far are destroyed
    without spinning (building on a context the signal has just shut down raises RCLError, which is
    that exit too).

    rclpy's own signal handlers are not chained here: a signal does not shut the context down under
    running callbacks and threads. The shutdown is one ordered step once the spin has returned (no
    callback runs any more): each node's timers are cancelled and its ``stop()`` is called if it
    has one (the relay's delivery threads, the recorder's bag), then, within
    :data:`~platoon_ros.nodes.shutdown.TEARDOWN_TIMEOUT_S`, every node is destroyed (its
    publishers with it) and the context shut down; a DDS teardown that does not return in time is
    left behind and the process exits with its status anyway (platoon_ros.nodes.shutdown).

    :param build: creates the nodes (after ``rclpy.init``) and appends each to the list it is
        given, so that those built before an error are destroyed too.
    :param bad_input: exceptions that mean a bad parameter: printed (one line on stderr) instead
        of a traceback, exit status 2.
    :return: the exit status: 2 for bad input, else the largest ``exit_code`` of the nodes
        (0 for a node without one).
    """
    global _process_handlers
    nodes: list[Node] = []
    status = 0
    try:
        if threading.current_thread() is threading.main_thread() and _process_handlers is None:
            _process_handlers = _SpinSignalHandlers(SignalHandlerOptions.NO)
            try:
                _process_handlers.install()
            # SIGINT before the handlers were in: rclpy shut the context down
            except KeyboardInterrupt:
                _process_handlers.received.append(signal.SIGINT)
                _process_handlers.install()
        build(nodes)
        if not (_process_handlers and _process_handlers.received):
            spin(nodes)
    except bad_input as err:
        print(err, file=sys.stderr)
        status = 2
    except (_SignalReceived, KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        if rclpy.ok():
            raise
    finally:
        for node in nodes:
            stop_node(node)
        status = status or max((getattr(node, 'exit_code', 0) for node in nodes), default=0)
        shutdown.within(lambda: destroy_all(nodes), 'the DDS teardown of its nodes')
        if _process_handlers is not None:
            # The process is about to exit: Python's finalization would put SIG_DFL back, and a
            # signal then would kill the process (exit status -2) instead of being ignored.
            for signum in _SIGNALS:
                signal.signal(signum, signal.SIG_IGN)
    return shutdown.exit_status(status)


def stop_node(node: Node) -> None:
    """
    Stop what a node does by itself: cancel its timers, call its ``stop()`` if it has one.

    The first step of the ordered shutdown (:func:`run_nodes`), once no callback runs: a node's
    ``stop()`` ends its own threads and files (idempotent), so that nothing publishes once its
    publishers are destroyed.
    """
    for timer in node.timers:
        timer.cancel()
    stop = getattr(node, 'stop', None)
    if stop is not None:
        stop()


def destroy_all(nodes: Iterable[Node]) -> None:
    """Destroy the nodes (their publishers, subscriptions, timers), then shut rclpy down."""
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown()


def request_shutdown(context: Context | None = None) -> None:
    """
    End the run of this process: shut ``context`` down so that :func:`spin` returns.

    Safe to call from a callback (e.g. a plant node whose scenario is over) or another thread,
    and more than once. Messages published just before may not reach their subscribers; a node
    that must deliver a last message waits for ``publisher.wait_for_all_acked(timeout)`` first.

    :param context: the context to shut down; the default context if None.
    """
    context = rclpy.get_default_context() if context is None else context
    context.try_shutdown()


def parse_node_args(description: str, argv: Sequence[str] | None = None) -> argparse.Namespace:
    """
    Parse a node's command line without ROS arguments; ``--help`` prints usage and exits 0.

    Call it before ``rclpy.init`` so that ``--help`` works without a ROS graph. Nodes take
    their settings as ROS parameters, so any argument other than ``--help`` and the ROS ones
    (after ``--ros-args``) is an error (usage on stderr, exit status 2).

    :param description: what the node does; shown by ``--help``.
    :param argv: the full command line with the program name first; ``sys.argv`` if None
        (the same default as ``rclpy.init(args=None)``).
    :return: the parsed (empty) namespace.
    """
    argv = list(sys.argv if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog=os.path.basename(argv[0]) if argv else None,
        description=plain(description),
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog='ROS arguments follow --ros-args, e.g. '
               '--ros-args -r __ns:=/vehicle_1 -p name:=value --params-file params.yaml')
    return parser.parse_args(remove_ros_args(argv)[1:])
