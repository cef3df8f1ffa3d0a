"""A lossy, delaying UDP relay on loopback, for the fault tests (``tests/test_faults.py``).

One side sends datagrams to the relay's port; the relay forwards them to ``upstream`` from a port
of its own, and forwards what comes back to the last address it heard from on the first side (one
peer per side: one Zenoh UDP unicast link). Each direction drops a seeded random share of the
datagrams and delays the rest by a fixed time, in order. Loss and delay can be changed while it
runs (``relay.downstream.loss = 1.0`` cuts the frames off), so a test can let a link establish
cleanly before it degrades it.

Bounded: it runs in daemon threads until :meth:`LossyRelay.close` (or the ``with`` block ends), or
at most ``max_s`` seconds, and keeps at most ``2 * MAX_QUEUED`` datagrams in flight (beyond that
they are dropped and counted as ``overflow``).
Only 127.0.0.1 is used.
"""

from __future__ import annotations

import heapq
import random
import select
import socket
import threading
import time
from dataclasses import dataclass, field

LOOPBACK = "127.0.0.1"
MAX_DATAGRAM = 65535
MAX_QUEUED = 4096  # datagrams in flight per direction (both share one queue of twice that)


@dataclass
class Direction:
    """One way through the relay: what it drops and delays, and what it counted."""

    loss: float = 0.0  # share of datagrams dropped, 0..1
    delay_s: float = 0.0  # added to each datagram kept
    seed: int = 0
    received: int = 0
    dropped: int = 0
    forwarded: int = 0
    overflow: int = 0
    _rng: random.Random = field(init=False, repr=False)

    def __post_init__(self):
        self._rng = random.Random(self.seed)

    def keep(self) -> bool:
        """Whether the next datagram goes through (counts it either way)."""
        self.received += 1
        if self.loss > 0 and self._rng.random() < self.loss:
            self.dropped += 1
            return False
        return True


class LossyRelay:
    """UDP relay 127.0.0.1:``port`` <-> 127.0.0.1:``upstream_port``.

    ``upstream`` is the way from the relay's port to ``upstream_port`` (what the connecting side
    sends), ``downstream`` the way back.
    """

    def __init__(self, upstream_port: int, upstream: Direction | None = None, downstream: Direction | None = None,
                 max_s: float = 60.0):  # fmt: skip
        self.upstream, self.downstream = upstream or Direction(seed=1), downstream or Direction(seed=2)
        self._target = (LOOPBACK, upstream_port)
        self._front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._front.bind((LOOPBACK, 0))
        self._back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._back.bind((LOOPBACK, 0))
        self.port = self._front.getsockname()[1]
        self._client: tuple[str, int] | None = None
        self._queue: list = []  # heap of (due, seq, socket, payload, address)
        self._seq = 0
        self._lock = threading.Condition()
        self._closed = threading.Event()
        self._deadline = time.monotonic() + max_s
        self._threads = [
            threading.Thread(target=self._receive, name="relay-receive", daemon=True),
            threading.Thread(target=self._send, name="relay-send", daemon=True),
        ]
        for t in self._threads:
            t.start()

    @property
    def endpoint(self) -> str:
        """The Zenoh endpoint of the relay's front port."""
        return f"udp/{LOOPBACK}:{self.port}"

    def _running(self) -> bool:
        return not self._closed.is_set() and time.monotonic() < self._deadline

    def _receive(self) -> None:
        while self._running():
            ready, _, _ = select.select([self._front, self._back], [], [], 0.05)
            for sock in ready:
                try:
                    payload, address = sock.recvfrom(MAX_DATAGRAM)
                except OSError:
                    continue
                if sock is self._front:
                    self._client = address
                    self._enqueue(self.upstream, self._back, payload, self._target)
                elif self._client is not None:
                    self._enqueue(self.downstream, self._front, payload, self._client)

    def _enqueue(self, way: Direction, sock, payload: bytes, address) -> None:
        if not way.keep():
            return
        with self._lock:
            if len(self._queue) >= 2 * MAX_QUEUED:
                way.overflow += 1
                return
            self._seq += 1
            heapq.heappush(self._queue, (time.monotonic() + way.delay_s, self._seq, sock, payload, address, way))
            self._lock.notify()

    def _send(self) -> None:
        while self._running():
            with self._lock:
                if not self._queue:
                    self._lock.wait(0.05)
                    continue
                due = self._queue[0][0]
                wait = due - time.monotonic()
                if wait > 0:
                    self._lock.wait(min(wait, 0.05))
                    continue
                _, _, sock, payload, address, way = heapq.heappop(self._queue)
            try:
                sock.sendto(payload, address)
                way.forwarded += 1
            except OSError:
                pass

    def close(self) -> None:
        self._closed.set()
        with self._lock:
            self._lock.notify_all()
        for t in self._threads:
            t.join(timeout=1.0)
        self._front.close()
        self._back.close()

    def __enter__(self) -> LossyRelay:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
