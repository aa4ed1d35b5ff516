"""platoon_ros.graph.interrupts: a Ctrl-C that lands in a finalizer is raised at the next poll."""
import os
import signal

from platoon_ros.graph import interrupts
import pytest


@pytest.fixture
def handler():
    """Install the platoon command's SIGINT handler for the test, Python's again after it."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    interrupts.install()
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        interrupts._pending = False


class SignalledWhileFinalized:
    """An object whose finalizer gets SIGINT, as rclpy's Future.__del__ did in a run."""

    def __del__(self):
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(1000):  # the handler runs between these bytecodes, inside __del__
            pass


def test_a_ctrl_c_outside_a_finalizer_is_a_keyboard_interrupt_at_once(handler):
    with pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(1000):
            pass
    interrupts.raise_pending()  # nothing pending


def test_a_ctrl_c_in_a_finalizer_is_raised_at_the_next_poll_once(handler):
    item = SignalledWhileFinalized()
    del item  # Python's own handler: "Exception ignored in ... __del__", the Ctrl-C lost
    with pytest.raises(KeyboardInterrupt):
        interrupts.raise_pending()
    interrupts.raise_pending()  # once


def test_an_ignored_sigint_stays_ignored():
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        interrupts.install()
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)
