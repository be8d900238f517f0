"""Wake-up calls between the ranks of one host, so a waiting rank sleeps instead of polling.

MPI libraries complete a shared-memory message only when the receiver polls. With more ranks
than cores (16 actors on a laptop, actors that wait on an external simulator) every poll of
an idle rank takes a core from a busy one and preempts it. A :class:`Bell` is a Unix datagram
socket per rank: after sending a message the sender rings the receiver's bell, and a waiting
receiver sleeps in ``select`` until it is rung (or a fallback timeout passes). A ring is only a
hint: the message itself always travels by MPI, and a lost or spurious ring costs one poll.

Bells are used when every rank of the communicator runs on one Linux host (abstract socket
names) and a test ring gets through to every rank; elsewhere (a cluster, with a core per rank)
waits poll as before. ``EXARL_BELLS=0`` turns them off.
"""

from __future__ import annotations

import os
import secrets
import select
import socket
import sys
from typing import Any


class Bell:
    """This rank's bell, and the addresses of its peers' bells (ranks of ``comm``)."""

    def __init__(self, sock: socket.socket, peers: list[bytes]):
        self.sock, self.peers = sock, peers

    @classmethod
    def of(cls, comm: Any) -> Bell | None:
        """Collective over ``comm``: a bell per rank, or None on every rank if bells cannot be used."""
        from mpi4py import MPI

        usable = sys.platform == "linux" and os.environ.get("EXARL_BELLS", "1") not in ("0", "")
        hosts = comm.allgather(MPI.Get_processor_name() if usable else None)
        if None in hosts or len(set(hosts)) > 1:
            return None
        token = comm.bcast(secrets.token_hex(8) if comm.Get_rank() == 0 else None, root=0)
        peers = [f"\0exarl-bell-{token}-{r}".encode() for r in range(comm.Get_size())]
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        try:
            sock.bind(peers[comm.Get_rank()])
            ok = True
        except OSError:
            ok = False
        if not all(comm.allgather(ok)):  # every rank rings or none does
            sock.close()
            return None
        sock.setblocking(False)
        bell = cls(sock, peers)
        comm.Barrier()  # every bell is bound before anyone rings
        bell.ring((comm.Get_rank() + 1) % comm.Get_size())  # can rings get through (one network namespace)?
        comm.Barrier()
        if not all(comm.allgather(bell.sleep(1.0) > 0)):
            sock.close()
            return None
        return bell

    def ring(self, rank: int) -> None:
        """Wake ``rank`` (after sending it a message). A full queue means it is rung already."""
        try:
            self.sock.sendto(b"!", self.peers[rank])
        except OSError:  # BlockingIOError: rung already; a peer that has exited: nothing to wake
            pass

    def sleep(self, timeout_s: float) -> int:
        """Sleep until rung or ``timeout_s`` passes; the number of rings (consumed)."""
        if not select.select([self.sock], [], [], timeout_s)[0]:
            return 0
        rings = 0
        try:
            while True:
                self.sock.recv(16)
                rings += 1
        except BlockingIOError:
            return rings


def ring(bell: Bell | None, rank: int) -> None:
    """Ring ``rank``'s bell if bells are in use."""
    if bell is not None:
        bell.ring(rank)
