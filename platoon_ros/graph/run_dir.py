"""The run directory of a run: its parameter files, node logs and the plant's record."""
from contextlib import contextmanager
from pathlib import Path
import shutil
import sys
import tempfile


class RunDirectory:
    """
    The run directory of a run (:func:`run_directory`).

    ``path`` is where it is, ``failed`` whether the run failed (True until the run says otherwise).
    """

    def __init__(self, path):
        self.path = Path(path)
        self.failed = True


@contextmanager
def run_directory(given, scenario_name, keep=False):
    """
    Yield the :class:`RunDirectory` of a run; remove a temporary one at the end.

    It is ``given`` (created by the run, kept), else a new temporary one
    (``platoon_<scenario>_XXXX`` in the system temp directory), removed at the end unless ``keep``,
    or the run failed once its nodes had started (their logs are there): then it is kept and said
    so on stderr. Ctrl-C is not a failure; any other exception is.
    """
    if given:
        yield RunDirectory(given)
        return
    directory = RunDirectory(tempfile.mkdtemp(prefix=f'platoon_{scenario_name}_'))
    try:
        yield directory
    except KeyboardInterrupt:
        directory.failed = False
        raise
    finally:
        if keep or (directory.failed and (directory.path / 'logs').is_dir()):
            print(f'platoon run: the run directory is kept: {directory.path}', file=sys.stderr)
        else:
            shutil.rmtree(directory.path, ignore_errors=True)
