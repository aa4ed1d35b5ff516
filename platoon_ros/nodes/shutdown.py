"""
Bounded teardown: a process of a run ends within a stated time, whatever its middleware does.

Destroying a node or shutting a context down can deadlock inside Fast DDS (seen: ``platoon run``
hung for 17 minutes in ``destroy_node`` after a completed run, deaf to SIGINT and SIGTERM, its
signal handlers waiting for a main thread stuck in C). Like ``ros2 launch``'s SIGINT, SIGTERM,
SIGKILL escalation, the teardown is given a deadline and the process leaves without it when it is
not met:

- :func:`within` runs a teardown in a daemon thread and waits for it at most ``timeout_s``
  (:data:`TEARDOWN_TIMEOUT_S`); a teardown that has not returned is abandoned, said once on
  stderr, and the caller goes on (``platoon run`` prints its summary and writes its ``--json``);
- :func:`exit_status` is the last step of a process: it returns the status already decided, or,
  after an abandoned teardown, flushes stdout and stderr and ends the process with that status
  by ``os._exit`` (the interpreter's own exit would wait for DDS's threads);
- a teardown that holds the interpreter lock in C, so that no Python thread can run, is ended
  :data:`HARD_EXIT_AFTER_S` later by ``faulthandler``'s C watchdog: the Python stacks on stderr
  and exit status 1.
"""
from collections.abc import Callable
import faulthandler
import os
import sys
import threading

#: How long a teardown (destroying nodes, shutting a context down) may take before the process
#: leaves without it (s, wall).
TEARDOWN_TIMEOUT_S = 5.0
#: How much longer a teardown that blocks every Python thread may take before faulthandler ends
#: the process (s, wall).
HARD_EXIT_AFTER_S = 5.0

#: What was abandoned in this process (one phrase each), in order.
abandoned: list[str] = []


def within(teardown: Callable[[], None], what: str, timeout_s: float = TEARDOWN_TIMEOUT_S) -> bool:
    """
    Run ``teardown`` with a deadline; return whether it finished.

    It runs in a daemon thread while the calling thread waits at most ``timeout_s`` (signals still
    reach the calling thread's handlers meanwhile). An exception it raises is re-raised here. If
    it has not returned in time it is left running, ``what`` is added to :data:`abandoned` and said
    on stderr, and :func:`exit_status` will end the process without waiting for it.

    :param teardown: what to do (no arguments).
    :param what: names it in the message, e.g. ``'the run monitor's DDS teardown'``.
    :param timeout_s: the deadline (s, wall), > 0.
    :raises ValueError: if ``timeout_s`` is not > 0.
    """
    if not timeout_s > 0:
        raise ValueError(f'timeout_s: expected a number of seconds > 0, got {timeout_s!r}')
    failure: list[BaseException] = []

    def run() -> None:
        try:
            teardown()
        except BaseException as err:  # handed to the caller, whatever it is
            failure.append(err)

    thread = threading.Thread(target=run, name='teardown', daemon=True)
    hard_exit = _arm_hard_exit(timeout_s + HARD_EXIT_AFTER_S)
    try:
        thread.start()
        thread.join(timeout_s)
    finally:
        if hard_exit:
            faulthandler.cancel_dump_traceback_later()
    if thread.is_alive():
        abandoned.append(what)
        print(f'{_program()}: {what} did not end within {timeout_s:g} s; leaving without it',
              file=sys.stderr, flush=True)
        return False
    if failure:
        raise failure[0]
    return True


def exit_status(status: int) -> int:
    """
    Return ``status``, the process's exit status, or exit with it now after an abandoned teardown.

    Call it last, with the status already decided: after :func:`within` gave up, stdout and stderr
    are flushed and the process ends by ``os._exit(status)``, without the interpreter's cleanup.
    """
    if abandoned:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass  # closed: nothing to flush
        os._exit(status)
    return status


def _arm_hard_exit(after_s: float) -> bool:
    """Have faulthandler end the process after ``after_s`` (s); False without a real stderr."""
    try:
        faulthandler.dump_traceback_later(after_s, exit=True, file=sys.__stderr__)
    except (AttributeError, ValueError, OSError):  # no stderr file (an embedding, a capture)
        return False
    return True


def _program() -> str:
    return os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else 'python'
