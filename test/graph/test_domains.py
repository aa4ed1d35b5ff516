"""platoon_ros.graph.domains: a ROS domain id per run, held by a flock that outlives no process."""
import fcntl
import os
import signal
import subprocess
import sys
from test.procs import wait_until

from platoon_ros.graph import domains
from platoon_ros.graph.domains import allocate_domain_id
import pytest

# A child that holds a lease from the lock directory argv[1] in argv[2]..argv[3], prints the id
# (or 'none'), and keeps it until the file argv[4] exists (at most 20 s).
HOLD_LEASE = """
import sys, time
from pathlib import Path
from platoon_ros.graph.domains import allocate_domain_id
try:
    lease = allocate_domain_id(int(sys.argv[2]), int(sys.argv[3]), lock_dir=Path(sys.argv[1]))
except RuntimeError:
    print('none', flush=True)
    sys.exit(0)
with lease:
    print(lease.domain_id, flush=True)
    deadline = time.monotonic() + 20
    while not Path(sys.argv[4]).exists() and time.monotonic() < deadline:
        time.sleep(0.02)
"""


def dead_pid() -> int:
    """Return the pid of a process that has exited and been reaped."""
    child = subprocess.Popen([sys.executable, '-c', 'pass'])
    child.wait(timeout=10)
    return child.pid


def test_a_lease_holds_its_id_and_the_next_one_starts_after_it(tmp_path):
    def after(domain_id):
        return 3 + (domain_id - 3 + 1) % 3

    with allocate_domain_id(3, 5, lock_dir=tmp_path) as first:
        assert 3 <= first.domain_id <= 5
        assert first.lock_path.read_text().strip() == str(os.getpid())
        with allocate_domain_id(3, 5, lock_dir=tmp_path) as second:
            assert second.domain_id == after(first.domain_id)
        assert not second.lock_path.exists()
        # The id just given back is the last to be handed out again (ghosts of its processes).
        with allocate_domain_id(3, 5, lock_dir=tmp_path) as third:
            assert third.domain_id == after(second.domain_id)
        with allocate_domain_id(3, 5, lock_dir=tmp_path) as fourth:  # 3 ids, 2 held
            assert fourth.domain_id == second.domain_id
    assert not first.lock_path.exists()
    first.release()  # idempotent


def test_allocation_fails_when_every_id_is_held(tmp_path):
    with allocate_domain_id(1, 2, lock_dir=tmp_path), allocate_domain_id(1, 2, lock_dir=tmp_path):
        with pytest.raises(RuntimeError, match=r'no free ROS domain id in 1\.\.2'):
            allocate_domain_id(1, 2, lock_dir=tmp_path)


def test_release_leaves_a_lock_that_another_process_holds(tmp_path):
    lease = allocate_domain_id(1, 1, lock_dir=tmp_path)
    lease.lock_path.write_text(f'{os.getppid()}\n')  # as if reclaimed by another process
    lease.release()
    assert lease.lock_path.read_text().strip() == str(os.getppid())


def test_stale_lock_of_a_dead_pid_is_reclaimed(tmp_path):
    stale = tmp_path / 'domain_1.lock'
    stale.write_text(f'{dead_pid()}\n')
    with allocate_domain_id(1, 1, lock_dir=tmp_path) as lease:
        assert lease.domain_id == 1
        assert stale.read_text().strip() == str(os.getpid())


def test_a_file_naming_a_live_pid_is_free_without_its_lock(tmp_path):
    # What a SIGKILLed holder whose pid was reused leaves: the kernel dropped its lock.
    (tmp_path / 'domain_1.lock').write_text(f'{os.getppid()}\n')
    with allocate_domain_id(1, 1, lock_dir=tmp_path) as lease:
        assert lease.domain_id == 1
        assert lease.lock_path.read_text().strip() == str(os.getpid())


def test_an_empty_lock_file_is_free(tmp_path):
    (tmp_path / 'domain_1.lock').touch()  # an allocator killed between open and write
    with allocate_domain_id(1, 1, lock_dir=tmp_path) as lease:
        assert lease.domain_id == 1


def test_a_lease_is_not_inherited_by_a_child_process(tmp_path):
    with allocate_domain_id(1, 1, lock_dir=tmp_path) as lease:
        fd = lease._fd
        assert not os.get_inheritable(fd)
        assert fcntl.fcntl(fd, fcntl.F_GETFD) & fcntl.FD_CLOEXEC


def test_default_lock_dir_is_shared_and_ids_avoid_zero():
    with allocate_domain_id() as lease:
        assert lease.lock_path.parent == domains.DEFAULT_LOCK_DIR
        assert domains.FIRST_DOMAIN_ID <= lease.domain_id <= domains.LAST_DOMAIN_ID
        assert lease.domain_id != 0


def _hold_leases(process_group, tmp_path, count, first, last):
    """
    Start ``count`` processes that allocate at once.

    Return their printed ids, then free them.
    """
    lock_dir, release = tmp_path / 'locks', tmp_path / 'release'
    lock_dir.mkdir(exist_ok=True)
    holders = [
        process_group.start_python(f'holder_{i}', '-c', HOLD_LEASE, str(lock_dir), str(first),
                                   str(last), str(release))
        for i in range(count)]
    ids = [wait_until(lambda h=h: h.stdout().strip(), 20.0, f'{h.name} printing its lease')
           for h in holders]
    release.touch()
    for holder in holders:
        assert holder.wait(10.0) == 0, holder.output_tail()
    assert not list(lock_dir.glob('domain_*.lock')), 'leases left behind'
    return ids


@pytest.mark.slow
def test_concurrent_processes_get_distinct_ids(process_group, tmp_path):
    ids = _hold_leases(process_group, tmp_path, count=8, first=1, last=7)
    granted = [int(i) for i in ids if i != 'none']
    assert sorted(granted) == list(range(1, 8)), ids
    assert ids.count('none') == 1


@pytest.mark.slow
def test_a_sigkilled_holder_releases_its_domain(process_group, tmp_path):
    lock_dir = tmp_path / 'locks'
    lock_dir.mkdir()
    holder = process_group.start_python('holder', '-c', HOLD_LEASE, str(lock_dir), '1', '1',
                                        str(tmp_path / 'never'))
    printed = wait_until(lambda: holder.stdout().strip(), 20.0, 'the holder printing its lease')
    assert printed == '1'
    with pytest.raises(RuntimeError):
        allocate_domain_id(1, 1, lock_dir=lock_dir)
    holder.send_signal(signal.SIGKILL)
    assert holder.wait(10.0) == -signal.SIGKILL
    with allocate_domain_id(1, 1, lock_dir=lock_dir) as lease:
        assert lease.domain_id == 1
        assert lease.lock_path.read_text().strip() == str(os.getpid())


@pytest.mark.slow
def test_only_one_of_concurrent_processes_reclaims_a_stale_lock(process_group, tmp_path):
    (tmp_path / 'locks').mkdir()
    (tmp_path / 'locks' / 'domain_1.lock').write_text(f'{dead_pid()}\n')
    ids = _hold_leases(process_group, tmp_path, count=6, first=1, last=1)
    assert sorted(ids) == ['1'] + ['none'] * 5


def test_the_last_lease_removes_the_lock_directory_and_the_next_one_makes_it_again(tmp_path):
    lock_dir = tmp_path / 'domains'
    with allocate_domain_id(lock_dir=lock_dir) as first:
        with allocate_domain_id(lock_dir=lock_dir) as second:
            assert second.domain_id != first.domain_id
        assert lock_dir.is_dir(), 'a lease is still in it'
    assert not lock_dir.exists(), 'nothing stays behind in the temp directory'
    with allocate_domain_id(lock_dir=lock_dir) as again:
        assert again.lock_path.exists()


def test_the_last_lease_also_removes_the_locks_of_killed_holders(tmp_path):
    lock_dir = tmp_path / 'domains'
    lock_dir.mkdir()
    (lock_dir / 'domain_7.lock').write_text(f'{dead_pid()}\n')  # a SIGKILLed run's, unlocked
    with allocate_domain_id(1, 3, lock_dir=lock_dir) as lease:
        assert (lock_dir / 'domain_7.lock').exists()
        held = lease.lock_path
    assert not held.exists() and not lock_dir.exists(), 'nothing stays behind'
