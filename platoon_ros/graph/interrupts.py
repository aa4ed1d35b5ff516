"""
A Ctrl-C that Python would swallow, raised again where a run polls.

Python raises KeyboardInterrupt in whatever the main thread runs when SIGINT comes. In a finalizer
(a ``__del__`` that garbage collection runs, e.g. rclpy's ``Future.__del__``) the exception is
printed as "Exception ignored" and lost, and ``platoon run`` went on as if Ctrl-C had never come
(seen: a lockstep run with a discovery server of its own outlived a test's SIGINT by 30 s, until
a second one). :func:`install` (the ``platoon`` command, before a command runs) replaces Python's
handler with :func:`handle_sigint`, which raises KeyboardInterrupt as Python's does, except inside
a finalizer, where it marks the interrupt pending; :func:`raise_pending`, called by the loops a
run polls in (platoon_ros.graph.monitor.RunMonitor.spin, platoon_ros.graph.launcher.Launcher.wait),
raises it there, within one poll. Plain Python, no rclpy import.
"""
import signal

_pending = False


def handle_sigint(signum, frame):
    """Raise KeyboardInterrupt, or mark it pending if ``frame`` runs inside a finalizer."""
    global _pending
    while frame is not None:
        if frame.f_code.co_name == '__del__':
            _pending = True
            return
        frame = frame.f_back
    raise KeyboardInterrupt


def raise_pending():
    """Raise the KeyboardInterrupt a finalizer would have swallowed, once."""
    global _pending
    if _pending:
        _pending = False
        raise KeyboardInterrupt


def install():
    """Handle SIGINT with :func:`handle_sigint`, unless SIGINT is ignored (``cmd &``: kept)."""
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, handle_sigint)
