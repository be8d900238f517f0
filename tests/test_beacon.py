"""The launcher's view of a job: which rank died first, and on what task."""

import subprocess
import sys
import textwrap

import pytest

from exarl.workflows import beacon

JOB = textwrap.dedent("""
    import os, signal, subprocess, sys, time
    RANK = '''
    import os, signal, sys, time
    from exarl.workflows.beacon import Beacon
    rank = int(sys.argv[1])
    b = Beacon.open(rank, "actor")
    if rank == 0:
        b.done()          # a clean exit is never blamed
        sys.exit(0)
    b.busy(0, 7, 2 * rank, 2 * rank + 2)
    if rank == 2:
        time.sleep(0.3)
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(60)
    '''
    ranks = [subprocess.Popen([sys.executable, "-c", RANK, str(r)]) for r in range(4)]
    ranks[2].wait()
    time.sleep(0.2)
    for p in ranks:
        p.kill()
    sys.exit(9)
""")


@pytest.mark.skipif(not hasattr(__import__("os"), "pidfd_open"), reason="needs pidfd_open (Linux)")
def test_watch_names_the_first_rank_to_die_and_its_task(tmp_path, monkeypatch):
    monkeypatch.setenv(beacon.JOB_DIR_VAR, str(tmp_path))
    job = subprocess.Popen([sys.executable, "-c", JOB])
    first = beacon.watch(job, tmp_path, ranks=4, poll_s=0.01)
    assert job.returncode == 9
    assert [s.rank for s in first] == [2]
    assert beacon.report(first).startswith("rank 2 (actor, pid ")
    assert beacon.report(first).endswith("died first, while running iteration 7, candidates 4..5")


def test_last_words_go_to_the_job_directory(tmp_path, monkeypatch):
    assert not beacon.record_error("exarl: error: nowhere to go")
    monkeypatch.setenv(beacon.JOB_DIR_VAR, str(tmp_path))
    assert beacon.record_error("exarl: error: one") and beacon.record_error("exarl: error: two")
    beacon.announce_run_dir(tmp_path / "run")
    assert beacon.errors(tmp_path) == "exarl: error: one\nexarl: error: two\n"
    assert beacon.run_dir(tmp_path) == str(tmp_path / "run")


def test_of_ranks_ending_together_the_busy_one_is_named():
    idle = beacon.RankState(2, 102, 0, "actor", beacon.IDLE, 0, 0, 0, 0)
    busy = beacon.RankState(1, 101, 0, "actor", beacon.BUSY, 0, 9, 4, 6)
    line = beacon.report([idle, busy])  # the idle peer's exit was seen first
    assert line == "rank 1 (actor, pid 101) died first, while running iteration 9, candidates 4..5 " \
                   "(1 other rank ended with it, between tasks)"
    assert beacon.report([idle]) == "rank 2 (actor, pid 102) died first, between tasks"
