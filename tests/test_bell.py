"""Bells: a waiting rank sleeps until rung, and polls soon while an announced message is due."""

import secrets
import socket
import sys
import threading
import time

import pytest

from exarl.workflows.bell import Bell, ring
from exarl.workflows.comm import Backoff

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="bells use abstract Unix sockets (Linux)")


def bells(n: int) -> list[Bell]:
    token = secrets.token_hex(4)
    peers = [f"\0exarl-bell-test-{token}-{r}".encode() for r in range(n)]
    out = []
    for r in range(n):
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        sock.bind(peers[r])
        sock.setblocking(False)
        out.append(Bell(sock, peers))
    return out


def test_rings_are_counted_and_consumed():
    a, b = bells(2)
    assert b.sleep(0.01) == 0
    ring(a, 1)
    ring(a, 1)
    assert b.sleep(0.01) == 2
    assert b.sleep(0.01) == 0
    ring(None, 1)  # no bells: nothing happens


def test_ringing_a_rank_that_is_gone_is_harmless():
    a, b = bells(2)
    b.sock.close()
    a.ring(1)


def test_an_idle_wait_sleeps_until_rung():
    a, b = bells(2)
    backoff = Backoff(bell=b, idle_s=5.0)
    timer = threading.Timer(0.05, a.ring, args=(1,))
    t0 = time.perf_counter()
    timer.start()
    backoff.pause()
    assert 0.04 < time.perf_counter() - t0 < 2.0  # woken by the ring, not the 5 s fallback
    assert backoff._credit == 1


def test_an_idle_wait_falls_back_to_a_timeout():
    _, b = bells(2)
    backoff = Backoff(bell=b, idle_s=0.05)
    t0 = time.perf_counter()
    backoff.pause()
    assert 0.04 < time.perf_counter() - t0 < 1.0
    assert backoff._credit == 0


def test_credit_polls_soon_until_the_message_arrives_or_the_short_schedule_runs_out():
    a, b = bells(2)
    backoff = Backoff(bell=b, idle_s=5.0, first_s=1e-4, max_s=1e-3)
    a.ring(1)
    a.ring(1)
    backoff.pause()  # consumes the two rings: two messages announced
    assert backoff._credit == 2
    backoff.reset(completed=1)
    t0 = time.perf_counter()
    backoff.pause()  # one still due: a short sleep, not the idle one
    assert time.perf_counter() - t0 < 1.0 and backoff._credit == 1
    pauses = 0
    while backoff._credit and pauses < 20:  # it never arrives (it was seen before its ring): give up
        backoff.pause()
        pauses += 1
    assert backoff._credit == 0 and pauses <= 6  # 0.2, 0.4, 0.8, 1 ms
    backoff.reset(completed=3)
    assert backoff._credit == 0
