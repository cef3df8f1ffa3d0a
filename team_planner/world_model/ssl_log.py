"""Recorded SSL games: the league's log file format, read record by record (and written, for tests
and recordings of our own).

A log is ``SSL_LOG_FILE``, a big-endian int32 version (1), then records of an int64 receive time
(ns), an int32 message type and an int32 size, then that many payload bytes. Types: 3 a referee
message, 4 an ``SSL_WrapperPacket``, 5 a tracker packet. Logs are often gzipped (read
transparently). A truncated or corrupt record stops the reading with :class:`LogError`, which
names its byte offset; every record before it has been delivered.
"""

from __future__ import annotations

import gzip
import struct
from collections.abc import Iterable, Iterator
from pathlib import Path

HEADER = b"SSL_LOG_FILE"
VERSION = 1
REFEREE, VISION, TRACKER = 3, 4, 5
MAX_RECORD_BYTES = 1 << 20  # no SSL message comes near this: a larger size is a corrupt record
_RECORD = struct.Struct(">qii")


class LogError(ValueError):
    """A log that cannot be read on, with the byte offset (in the uncompressed stream) where it fails."""


def records(path: str | Path) -> Iterator[tuple[int, int, bytes]]:
    """``(receive_time_ns, message_type, payload)`` of every record of the log at ``path``, in order."""
    with open(path, "rb") as raw:
        gzipped = raw.read(2) == b"\x1f\x8b"
    with gzip.open(path, "rb") if gzipped else open(path, "rb") as stream:
        yield from _records(stream)


def _records(stream) -> Iterator[tuple[int, int, bytes]]:
    try:
        head = stream.read(len(HEADER) + 4)
    except (OSError, EOFError) as exc:
        raise LogError(f"byte 0: cannot read the log: {exc}") from None
    if head[: len(HEADER)] != HEADER or len(head) < len(HEADER) + 4:
        raise LogError(f"byte 0: not an SSL log (no {HEADER.decode()} header)")
    (version,) = struct.unpack(">i", head[len(HEADER) :])
    if version != VERSION:
        raise LogError(f"byte {len(HEADER)}: log version {version}, only {VERSION} is known")
    offset = len(head)
    while True:
        try:
            fixed = stream.read(_RECORD.size)
            if not fixed:
                return
            if len(fixed) < _RECORD.size:
                raise LogError(f"byte {offset}: truncated record header ({len(fixed)} of {_RECORD.size} bytes)")
            t_ns, kind, size = _RECORD.unpack(fixed)
            if not 0 <= size <= MAX_RECORD_BYTES:
                raise LogError(f"byte {offset}: record of type {kind} claims {size} bytes")
            payload = stream.read(size)
        except (OSError, EOFError, gzip.BadGzipFile) as exc:  # a cut or damaged gzip stream
            raise LogError(f"byte {offset}: cannot read on: {exc}") from None
        if len(payload) < size:
            raise LogError(f"byte {offset}: truncated record of type {kind} ({len(payload)} of {size} bytes)")
        yield t_ns, kind, payload
        offset += _RECORD.size + size


def write(path: str | Path, items: Iterable[tuple[int, int, bytes]], gzipped: bool = False) -> None:
    """A log of ``(receive_time_ns, message_type, payload)`` records at ``path`` (gzip if asked)."""
    with gzip.open(path, "wb") if gzipped else open(path, "wb") as out:
        out.write(HEADER + struct.pack(">i", VERSION))
        for t_ns, kind, payload in items:
            out.write(_RECORD.pack(t_ns, kind, len(payload)) + payload)
