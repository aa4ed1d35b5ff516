"""
Progress of the long ``platoon`` commands: one bar on stderr, only on a terminal.

``run``, ``tune``, ``compare``, ``play``, ``report`` and ``record`` show one (tqdm) while they work
when stderr is a terminal, and nothing when it is not (a pipe, a file, a test) or with ``--quiet``.
The bar is erased when the command ends: what it prints on stdout is the same either way.

Its rate and time left are measured from the first step counted, not from the start (a run's
start-up, a bag's first read), and shown only once they mean something: :data:`ESTIMATE_AFTER_S`
after that step and :data:`ESTIMATE_AFTER_FRACTION` of the total further; until then they are
``?``.
"""
import os
import sys

from tqdm import tqdm

#: Least time between two redraws of a bar (s).
REDRAW_S = 0.5
#: Columns and rows of a terminal that does not say its size.
FALLBACK_SIZE = (80, 24)
#: Least time (s) after the first step counted before a bar shows a rate and a time left.
ESTIMATE_AFTER_S = 5.0
#: Least fraction of the total counted after the first step before a bar shows a time left.
ESTIMATE_AFTER_FRACTION = 0.02


class _Bar(tqdm):
    """A tqdm bar whose rate (so its time left) counts from its first step, once it means it."""

    def __init__(self, *args, **kwargs):
        self._first = None  # (count, time s) at the first step counted; tqdm draws in __init__
        super().__init__(*args, **kwargs)

    def update(self, n=1):
        """Count ``n`` more steps (tqdm's), the first one's count and time kept."""
        if self._first is None and n and not self.disable:
            self._first = (self.n, self._time())
        return super().update(n)

    def reset(self, total=None):
        """Start again at 0 (tqdm's), measuring the rate from the next step."""
        self._first = None
        return super().reset(total)

    @property
    def format_dict(self):
        """Return tqdm's fields, ``rate`` from the first step (0, shown ``?``, while too early)."""
        fields = super().format_dict
        fields['rate'] = estimated_rate(self._first, self.n, self.total,
                                        self._time() if self._first else 0.0)
        return fields


def estimated_rate(first, n, total, now_s):
    """
    Return the steps per second from the first step counted to ``n``, or 0 while too early.

    :param first: ``(count, time s)`` at the first step counted, or None before it.
    :param n: the count now.
    :param total: the count at the end, or None (unknown: only the time rule applies).
    :param now_s: the time now (s, the clock of ``first``).
    :return: the rate (steps/s), or 0 before :data:`ESTIMATE_AFTER_S` have passed since the first
        step and :data:`ESTIMATE_AFTER_FRACTION` of ``total`` was counted since.
    """
    if first is None:
        return 0.0
    count, then_s = first
    elapsed_s, done = now_s - then_s, n - count
    if elapsed_s < ESTIMATE_AFTER_S or done <= 0 or (
            total and done < ESTIMATE_AFTER_FRACTION * total):
        return 0.0
    return done / elapsed_s


def add_quiet_option(parser):
    """Add ``--quiet`` to a subcommand's parser."""
    parser.add_argument('--quiet', '-q', action='store_true',
                        help='show no progress (shown on stderr only when it is a terminal)')


def progress(args, total=None, unit='it', desc=None, bar_format=None):
    """
    Return a progress bar on stderr for the command line ``args``.

    It is disabled (every call a no-op) when stderr is not a terminal or with ``--quiet``.

    :param total: the count at the end (None: unknown, the bar shows the count and rate only).
    :param unit: what is counted (``period``, ``run``, ``s``...).
    :param desc: the text before the bar.
    :param bar_format: tqdm's ``bar_format``; None: tqdm's own.
    """
    enabled = not getattr(args, 'quiet', False) and sys.stderr.isatty()
    # A terminal that says it has no size (a bare pseudo-terminal) gets FALLBACK_SIZE: tqdm would
    # draw nothing on it.
    sized = enabled and min(os.get_terminal_size(sys.stderr.fileno())) > 0
    columns, rows = (None, None) if sized else FALLBACK_SIZE
    return _Bar(total=total, unit=f' {unit}', desc=desc, file=sys.stderr, disable=not enabled,
                leave=False, mininterval=REDRAW_S, dynamic_ncols=sized, ncols=columns, nrows=rows,
                bar_format=bar_format)


def echo(bar, text):
    """Print ``text`` on stdout as ``print`` does, the bar cleared first and drawn again after."""
    if bar.disable:
        print(text, flush=True)
    else:
        bar.write(text, file=sys.stdout)
        sys.stdout.flush()
