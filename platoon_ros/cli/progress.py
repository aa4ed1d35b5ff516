"""
Progress of the long ``platoon`` commands: one bar on stderr, only on a terminal.

``run``, ``tune``, ``compare``, ``play``, ``report`` and ``record`` show one (tqdm) while they work
when stderr is a terminal, and nothing when it is not (a pipe, a file, a test) or with ``--quiet``.
The bar is erased when the command ends: what it prints on stdout is the same either way.
"""
import os
import sys

from tqdm import tqdm

#: Least time between two redraws of a bar (s).
REDRAW_S = 0.5
#: Columns and rows of a terminal that does not say its size.
FALLBACK_SIZE = (80, 24)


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
    return tqdm(total=total, unit=f' {unit}', desc=desc, file=sys.stderr, disable=not enabled,
                leave=False, mininterval=REDRAW_S, dynamic_ncols=sized, ncols=columns, nrows=rows,
                bar_format=bar_format)


def echo(bar, text):
    """Print ``text`` on stdout as ``print`` does, the bar cleared first and drawn again after."""
    if bar.disable:
        print(text, flush=True)
    else:
        bar.write(text, file=sys.stdout)
        sys.stdout.flush()
