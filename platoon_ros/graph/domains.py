"""
ROS domain ids leased to runs: one run per id on this machine at a time.

:class:`DomainLease` (from :func:`allocate_domain_id`) reserves a ROS domain id that no other run
on this machine holds at the same time, so parallel test runs and demos cannot cross-talk: an
exclusive ``flock`` that the kernel releases when its process ends, however it ends. Plain Python
(no rclpy import), like platoon_ros.graph.ros_env, which builds the environment that carries the
id.
"""
import fcntl
import os
from pathlib import Path
import random
import tempfile

#: Domain ids handed out by :func:`allocate_domain_id`, inclusive. 0 (everyone's default) is left
#: out; Fast DDS's UDP ports for ids up to 101 stay below Linux's ephemeral range (32768 and up).
FIRST_DOMAIN_ID = 1
LAST_DOMAIN_ID = 100

#: Where the domain lock files live: shared by every user and run on this machine.
DEFAULT_LOCK_DIR = Path(tempfile.gettempdir()) / 'platoon_ros_domains'
#: The file of DEFAULT_LOCK_DIR that names the id the next lease starts its search at.
NEXT_FILE = 'next'


class DomainLease:
    """
    A ROS domain id reserved for one run; a context manager that releases it on exit.

    The reservation is an exclusive ``flock`` of the file ``<lock_dir>/domain_<id>.lock``, held on
    a file descriptor that stays open for the lease's lifetime. The kernel drops the lock when the
    descriptor is closed, which happens when the process exits however it ends (SIGKILL
    included), so a lease never outlives its process and nothing has to be reclaimed. The file
    names the holder's pid, for people only: the allocation looks at the lock, not at the pid. Use
    :func:`allocate_domain_id` to get one.

    The lease belongs to the process that allocated it: the descriptor is not inherited by the
    children it starts (close-on-exec), so stop them before the allocating process exits.

    :param domain_id: the reserved ROS domain id.
    :param lock_path: the lock file that holds the reservation.
    :param fd: the open descriptor that holds the ``flock`` (None: the lease holds no lock).
    """

    def __init__(self, domain_id: int, lock_path: Path, fd: int | None = None) -> None:
        self.domain_id = domain_id
        self.lock_path = lock_path
        self._fd = fd
        self._pid = os.getpid()

    def release(self) -> None:
        """
        Give the domain id back.

        Idempotent. The lock file is removed while the lock is still held (a process that opened
        it meanwhile sees that and opens the new one), unless it no longer names this process; so
        are the other lock files nobody holds (:func:`_remove_stale_locks`: a SIGKILLed
        holder's), and the directory too once it is empty, so that nothing stays behind in the
        temp directory (a process about to create a lock in it makes it again,
        :func:`_try_lock`).
        """
        fd, self._fd = self._fd, None
        if fd is None:
            return
        try:
            if os.getpid() == self._pid and _lock_owner(self.lock_path) == self._pid and \
                    os.stat(self.lock_path).st_ino == os.fstat(fd).st_ino:
                self.lock_path.unlink()
        except (FileNotFoundError, PermissionError):
            pass  # gone already, or another user's file in the sticky directory
        finally:
            os.close(fd)  # releases the flock (in a forked child only its copy of the descriptor)
        lock_dir = self.lock_path.parent
        _remove_stale_locks(lock_dir, self.lock_path)
        try:
            if not any(lock_dir.glob('domain_*.lock')):  # the last lease: nothing stays behind
                (lock_dir / NEXT_FILE).unlink()
            lock_dir.rmdir()
        except OSError:
            pass  # other leases in it, or another user's directory

    def __enter__(self) -> 'DomainLease':
        return self

    def __exit__(self, *exc_info) -> None:
        self.release()

    def __repr__(self) -> str:
        return f'DomainLease(domain_id={self.domain_id}, lock_path={str(self.lock_path)!r})'


def allocate_domain_id(first: int = FIRST_DOMAIN_ID, last: int = LAST_DOMAIN_ID,
                       lock_dir: Path | None = None) -> DomainLease:
    """
    Reserve a ROS domain id in ``first..last`` that no live process holds.

    The first free one after the id handed out last on this machine (``<lock_dir>/next``, kept
    while any lease is held; without it, from a random id), so that a domain just given back is
    the last to be handed out again: the discovery data of a process that ended without saying so
    (SIGKILL) stays in Fast DDS for its participant's lease duration, and a run started on the same
    domain within it would take that process for a foreign node.

    :param first: lowest id to hand out (inclusive).
    :param last: highest id to hand out (inclusive).
    :param lock_dir: directory of the lock files; :data:`DEFAULT_LOCK_DIR` by default, which
        every run on the machine shares (pass another one only to test this function).
    :return: the lease; release it (or use it as a context manager) when the run is over.
    :raises RuntimeError: if every id in the range is held by a live process.
    """
    if not 0 <= first <= last <= 232:
        raise ValueError(f'need 0 <= first <= last <= 232, got first={first}, last={last}')
    lock_dir = DEFAULT_LOCK_DIR if lock_dir is None else Path(lock_dir)
    _make_shared_dir(lock_dir)
    count = last - first + 1
    start = _next_domain_id(lock_dir, first, last)
    for i in range(count):
        domain_id = first + (start - first + i) % count
        lock_path = lock_dir / f'domain_{domain_id}.lock'
        fd = _try_lock(lock_path)
        if fd is not None:
            _write_next(lock_dir, first + (domain_id - first + 1) % count)
            return DomainLease(domain_id, lock_path, fd)
    raise RuntimeError(
        f'no free ROS domain id in {first}..{last}: every lock in {lock_dir} is held by a live '
        'process')


def _next_domain_id(lock_dir: Path, first: int, last: int) -> int:
    """Return the id the next lease starts at: ``<lock_dir>/next`` if in range, else at random."""
    try:
        next_id = int((lock_dir / NEXT_FILE).read_text())
    except (OSError, ValueError):
        next_id = -1
    # Not a run's randomness: only where the search for a free domain starts.
    return next_id if first <= next_id <= last else random.SystemRandom().randint(first, last)


def _write_next(lock_dir: Path, next_id: int) -> None:
    """
    Write ``next_id`` into ``<lock_dir>/next``.

    A reader that meets it half written starts from a random id (:func:`_next_domain_id`).
    """
    try:
        (lock_dir / NEXT_FILE).write_text(f'{next_id}\n')
    except OSError:
        pass  # another user's file in the sticky directory: the search then starts elsewhere


def _make_shared_dir(path: Path) -> None:
    """Create ``path`` writable by every user (sticky, like /tmp) if it does not exist."""
    try:
        path.mkdir(parents=True)
    except FileExistsError:
        return
    try:
        path.chmod(0o1777)
    except PermissionError:
        pass


def _try_lock(lock_path: Path) -> int | None:
    """
    Take the exclusive ``flock`` of ``lock_path`` without waiting.

    Return the descriptor that holds it, with this pid written into the file, or None if another
    open descriptor (a live process) holds it. A file that its holder removed between this
    process's open and lock is not the lease any more: the new one at the path is tried.
    """
    while True:
        try:
            fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except FileNotFoundError:  # the last lease of the directory removed it meanwhile
            _make_shared_dir(lock_path.parent)
            continue
        except PermissionError as error:  # another user's file: flock works read-only too
            try:
                fd = os.open(lock_path, os.O_RDONLY | os.O_CLOEXEC)
            except FileNotFoundError:
                if not os.access(lock_path.parent, os.W_OK):
                    raise error from None
                continue  # its holder just removed it: create it
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return None
        try:
            current = os.stat(lock_path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            current = False
        if current:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f'{os.getpid()}\n'.encode(), 0)
    except OSError:
        pass  # read-only descriptor of another user's file: the lock is what counts
    return fd


def _remove_stale_locks(lock_dir: Path, own: Path) -> None:
    """
    Remove the lock files of ``lock_dir`` but ``own`` that no live process holds (a killed one's).

    Each is removed while this process holds its lock, as :meth:`DomainLease.release` removes its
    own: an allocator that opened it meanwhile finds it gone after its lock and opens a new one.
    """
    for lock_path in lock_dir.glob('domain_*.lock'):
        if lock_path == own:
            continue
        try:
            fd = os.open(lock_path, os.O_RDONLY | os.O_CLOEXEC)
        except OSError:
            continue  # removed meanwhile, or not readable
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            if os.stat(lock_path).st_ino == os.fstat(fd).st_ino:
                lock_path.unlink()
        except OSError:
            pass  # held by a live process, gone meanwhile, or another user's file
        finally:
            os.close(fd)


def _lock_owner(lock_path: Path) -> int | None:
    """Return the pid written in a lock file, or None if it is missing or holds no pid."""
    try:
        text = lock_path.read_text().strip()
    except (FileNotFoundError, PermissionError):
        return None
    return int(text) if text.isdigit() else None


def pid_alive(pid: int) -> bool:
    """Whether a process with this pid exists (a zombie counts as alive)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # exists, owned by another user
    return True
