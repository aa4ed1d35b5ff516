"""
Output options of the ``platoon`` commands, checked before anything starts.

Every subcommand that writes (``--json``, ``--plots``, ``--plot``, ``--record``, ``--run-dir``,
``--out``, ``--output``) checks each of its output paths first, as ``ros2 bag record`` refuses an
existing output before it records: what is there is of the kind expected, and where it is still to
be made can be made. A refusal is one line naming the option, the path and what was expected
(:class:`~platoon_ros.cli.common.CliError`, exit status 2), before any node starts or any file is
written, so a command line it refuses leaves nothing behind.
"""
import os
from pathlib import Path
import shutil
import tempfile

from platoon_ros.cli.common import CliError

#: A file, replaced if it exists (``--json``, ``--plot``).
FILE = 'file'
#: A directory that may exist; what the command writes into it is replaced (``--plots``,
#: ``--out``).
DIRECTORY = 'directory'
#: A directory that must not exist yet (a bag: ``--record``, ``--output``; ``--run-dir``).
NEW_DIRECTORY = 'new directory'
KINDS = (FILE, DIRECTORY, NEW_DIRECTORY)


def check_outputs(*outputs):
    """
    Check every ``(option, path, kind)`` of ``outputs``; a None path (option not given) passes.

    :param outputs: the option as the user types it (``'--json'``), its value (a path or None) and
        one of :data:`KINDS`.
    :raises CliError: for the first path that cannot be written as its kind.
    """
    for option, path, kind in outputs:
        if path is not None:
            check_output(option, path, kind)


def check_output(option, path, kind):
    """
    Check that the output ``path`` of ``option`` can be written as a ``kind`` (:data:`KINDS`).

    An existing path must be of the kind (a file for :data:`FILE`, a directory for
    :data:`DIRECTORY`, nothing for :data:`NEW_DIRECTORY`) and writable; a path still to be made
    needs its nearest existing ancestor to be a directory in which a directory can be made (tried
    with a directory made and removed at once: permissions alone do not say it, for root or in
    /proc).

    :raises CliError: naming ``option``, ``path`` and what was expected.
    :raises ValueError: for a ``kind`` not in :data:`KINDS` (a programming error).
    """
    if kind not in KINDS:
        raise ValueError(f'kind must be one of {KINDS}, got {kind!r}')
    path = Path(path)
    expected = f'expected a {kind}' + (' (it is replaced if it exists)' if kind == FILE else '')
    if path.is_symlink() and not path.exists():
        raise CliError(f'{option} {path}: a broken symbolic link; {expected}')
    if path.exists():
        if kind == NEW_DIRECTORY:
            raise CliError(f'{option} {path}: already exists; expected a new directory (remove '
                           'it or name another)')
        if kind == FILE and path.is_dir():
            raise CliError(f'{option} {path}: is a directory; {expected}')
        if kind == DIRECTORY and not path.is_dir():
            raise CliError(f'{option} {path}: is not a directory; expected a directory')
        if not os.access(path, os.W_OK):
            raise CliError(f'{option} {path}: is not writable; {expected}')
        return
    ancestor = Path(os.path.abspath(path)).parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise CliError(f'{option} {path}: {ancestor} is not a directory; {expected}')
    try:
        os.rmdir(tempfile.mkdtemp(prefix='.platoon_check_', dir=ancestor))
    except OSError as err:
        raise CliError(f'{option} {path}: cannot be created in {ancestor} '
                       f'({err.strerror}); {expected}') from None


def replaced(directory):
    """
    Return ``directory`` (a Path) after removing what an earlier command left there.

    The runs a command keeps under its ``--out`` (``runs/``): each of its runs needs a new run
    directory, so that a second ``platoon compare --ros`` or ``platoon check`` into the same
    ``--out`` replaces the first's, as its other files are.
    """
    directory = Path(directory)
    shutil.rmtree(directory, ignore_errors=True)
    return directory
