"""Receiving on Zenoh: every way a process of the team takes its samples, in its own loop.

:class:`Latest` keeps only the newest sample of a key (an agent's world frame, the world model's
command per robot), :class:`Queued` every sample in a bounded queue (a recorder, a printer),
:class:`Stamped` every sample with its arrival time (a watcher measuring latency), :class:`Tokens`
and :class:`AliveTracker` the liveliness tokens of the team's processes. Only :class:`Stamped` and
:class:`CallbackLatest` run Python on Zenoh's threads; the others leave the samples in Zenoh's own
channels until the caller's loop takes them.
"""

from __future__ import annotations

import threading
import time
from collections import deque

import zenoh

from team_planner.planning.protocol import Keys

LATEST_RING = 256  # samples of one key held between two reads: a flood displaces no good sample (see Latest)
WAKE = b"team-planner/wake"  # the attachment that marks Latest's own wake-up samples
QUEUE_DEPTH = 4096  # samples a Queued keeps for a loop that falls behind (bounded: the oldest or newest go)
TOKEN_QUEUE = 1024  # liveliness changes waiting for the loop


class Latest:
    """The newest *valid* sample on a key, validated in the caller's loop as it takes the samples.

    ``check(payload) -> message`` raises ValueError (``protocol.ProtocolError``) for a bad one;
    every bad sample goes to ``reject(error)`` (also in the caller's loop), none displaces a good
    one. Without ``check`` every sample is valid and the payload is the message. Zenoh's ring
    channel holds up to :data:`LATEST_RING` samples between two reads: a loop at 60 Hz keeps every
    sample of a flood of up to 15,000 a second on one key (so each reject is counted), or of 1,000
    a second through a quarter-second stall of a loaded machine; it never keeps a backlog older
    than one read. Zenoh itself drops a message larger than the session's
    ``max_message_size`` (:func:`team_planner.transport.session.make_config`) before it reaches us.

    No Python runs on Zenoh's threads: a Python callback there costs a hand-over of the GIL and a
    second wake-up per message (about 0.15 ms of CPU here), and makes Zenoh wait for the GIL.
    :meth:`wait` sleeps inside Zenoh instead of polling. Zenoh's blocking receive has no timeout,
    so for :meth:`wait` an alarm thread sends this session an empty, session-local sample
    (:meth:`wake`) once nothing has arrived for the timeout: it wakes up about once per timeout,
    not once per sample.
    """

    def __init__(self, session: zenoh.Session, key: str, check=None, reject=None):
        self._session, self._key = session, key
        self._check = check or (lambda payload: payload)
        self._reject = reject or (lambda error: None)
        self._subscriber = session.declare_subscriber(key, zenoh.handlers.RingChannel(LATEST_RING))
        self._alarm: _Alarm | None = None

    def take(self):
        """The newest valid message among the samples since the last take, or None."""
        return self._newest(self._subscriber.try_recv())[0]

    def wait(self, timeout_s: float):
        """The newest valid message; sleeps until one arrives, or returns None after about
        ``timeout_s`` without one (bad samples meanwhile are rejected and the wait goes on).

        The main thread runs Python's signal handlers only between two waits, so a SIGTERM takes
        effect within one frame or one timeout.
        """
        deadline = time.monotonic() + timeout_s
        if self._alarm is None:
            self._alarm = _Alarm(self.wake, timeout_s)
        while True:
            self._alarm.arm(deadline - time.monotonic())
            message, woken = self._newest(self._subscriber.recv())
            if message is not None or woken:
                return message

    def wake(self) -> None:
        """Make a :meth:`wait` under way return None now (only this session sees the sample)."""
        self._session.put(self._key, b"", attachment=WAKE, allowed_destination=zenoh.Locality.SESSION_LOCAL)

    def _newest(self, sample) -> tuple:
        """Every sample from ``sample`` on, checked in arrival order: ``(the last good message or
        None, whether a wake-up came)``."""
        newest, woken = None, False
        while sample is not None:
            if _is_wake(sample):
                woken = True
            else:
                newest = self._checked(sample.payload, newest)
            sample = self._subscriber.try_recv()
        return newest, woken

    def _checked(self, payload, previous):
        """``payload``'s message if it is good, else ``previous`` (``payload`` rejected)."""
        try:
            return self._check(payload.to_bytes())
        except ValueError as error:
            self._reject(error)
            return previous

    def close(self) -> None:
        if self._alarm is not None:
            self._alarm.close()
        self._subscriber.undeclare()


def _is_wake(sample) -> bool:
    attachment = sample.attachment
    return attachment is not None and attachment.to_bytes() == WAKE


class _Alarm:
    """A thread that calls ``wake`` when :meth:`arm` was last called more than the timeout ago."""

    def __init__(self, wake, timeout_s: float):
        self._wake, self._timeout_s = wake, timeout_s
        self._armed_at = time.monotonic()
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._run, name="latest-alarm", daemon=True)
        self._thread.start()

    def arm(self, timeout_s: float) -> None:
        # two plain assignments, no lock or notify: the alarm thread reads them when it wakes
        self._timeout_s, self._armed_at = max(timeout_s, 0.001), time.monotonic()

    def _run(self) -> None:
        while not self._closed.is_set():
            left = self._armed_at + self._timeout_s - time.monotonic()
            if left > 0:
                self._closed.wait(left)
                continue
            self._armed_at = time.monotonic()  # once per timeout while nothing comes, not in a loop
            try:
                self._wake()
            except zenoh.ZError:  # the session closed before its Latest did: nobody is waiting
                return

    def close(self) -> None:
        self._closed.set()
        self._thread.join(timeout=1.0)


class Stamped:
    """Every sample on a key with its arrival time, for a watcher that measures latency.

    Zenoh's thread only appends ``(time.time(), payload)`` to a bounded deque (the oldest fall off
    past ``limit``); the caller drains it whenever it likes, so the stamp is the arrival, not the
    moment the loop got round to it, and the loop need not poll.
    """

    def __init__(self, session: zenoh.Session, key: str, limit: int = 16384):
        self._samples: deque = deque(maxlen=limit)
        self._subscriber = session.declare_subscriber(key, self._put)

    def _put(self, sample) -> None:  # runs on Zenoh's thread
        self._samples.append((time.time(), sample.payload.to_bytes()))

    def drain(self):
        """``(arrival_s, payload)`` of every sample since the last drain, oldest first."""
        while self._samples:
            yield self._samples.popleft()


class Queued:
    """Every sample on a key in Zenoh's own bounded queue, taken by the caller's loop: no Python runs
    on Zenoh's threads, for messages whose arrival time does not matter (world frames carry their
    publication time, events their frame).

    A FIFO keeps the oldest ``depth`` samples once the loop falls behind (a recorder logs them in
    order); ``ring=True`` keeps the newest instead (a printer may skip what it cannot show).
    """

    def __init__(self, session: zenoh.Session, key: str, depth: int = QUEUE_DEPTH, ring: bool = False):
        handler = (zenoh.handlers.RingChannel if ring else zenoh.handlers.FifoChannel)(depth)
        self._subscriber = session.declare_subscriber(key, handler)

    def take(self) -> tuple[str, bytes] | None:
        """The oldest queued sample as ``(key, payload)``, or None when the queue is empty."""
        sample = self._subscriber.try_recv()
        return None if sample is None else (str(sample.key_expr), sample.payload.to_bytes())

    def drain(self):
        """``(None, payload)`` of every queued sample, oldest first (the shape of :meth:`Stamped.drain`)."""
        while (sample := self.take()) is not None:
            yield None, sample[1]


class Tokens:
    """Liveliness tokens on a key expression as they appear and vanish (those already live first),
    queued in Zenoh's own channel for the caller's loop."""

    def __init__(self, session: zenoh.Session, key: str, depth: int = TOKEN_QUEUE):
        handler = zenoh.handlers.FifoChannel(depth)
        self._subscriber = session.liveliness().declare_subscriber(key, history=True, handler=handler)

    def changes(self):
        """``(key, joined)`` of every token that appeared (True) or vanished (False) since the last call."""
        while (sample := self._subscriber.try_recv()) is not None:
            yield str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT


class AliveTracker:
    """Which processes of the team are live, from their liveliness tokens (read in the caller's loop)."""

    def __init__(self, session: zenoh.Session, keys: Keys):
        self._prefix = f"{keys.root}/alive/"
        self._tokens = Tokens(session, keys.alive_all)
        self.live: set[tuple[str, str]] = set()

    def poll(self) -> list[tuple[str, str, bool]]:
        """Apply the changes since the last poll; returns them as ``(kind, name, joined)``."""
        changes = []
        for key, joined in self._tokens.changes():
            kind, _, name = key[len(self._prefix) :].partition("/")
            (self.live.add if joined else self.live.discard)((kind, name))
            changes.append((kind, name, joined))
        return changes

    def agents(self) -> set[int]:
        """Robot ids whose agent is live."""
        return {int(name) for kind, name in self.live if kind == "agent" and name.isdigit()}


class CallbackLatest:
    """How :class:`Latest` received before: a Python callback on Zenoh's thread, a slot and an Event.

    Kept for ``bench reply``, which measures what that costs against :class:`Latest`.
    """

    def __init__(self, session: zenoh.Session, key: str):
        self._payload, self._ready = None, threading.Event()
        self._subscriber = session.declare_subscriber(key, self._put)

    def _put(self, sample) -> None:
        self._payload = sample.payload.to_bytes()
        self._ready.set()

    def wait(self, timeout_s: float) -> bytes | None:
        self._ready.wait(timeout_s)
        if not self._ready.is_set():
            return None
        self._ready.clear()
        payload, self._payload = self._payload, None
        return payload

    def close(self) -> None:
        self._subscriber.undeclare()
