"""Dependency-free reader of the LCM event log format (what lcm-logger and qm_supervisor write).

Each event on disk is, big-endian:
    uint32 sync word 0xEDA1DA01, int64 event number, int64 timestamp [us],
    int32 channel length, int32 data length, channel bytes, data bytes.

    from lcmlog import LogReader, Decoder
    log = LogReader("run.lcmlog")
    dec = Decoder()                      # the generated qm.*_t types, matched by fingerprint
    for ev in log:                       # Event(event_number, timestamp, channel, data)
        msg = dec.decode(ev.data)        # a qm.*_t instance, or None for an unknown type
    if log.truncated: print(log.warning)

A truncated last event (e.g. a writer killed mid-write) is reported through `truncated` and
`warning` after iteration; the events before it are returned normally. Garbage between events is
skipped by searching for the next sync word and counted in `skipped_bytes`.
"""

import importlib
import struct
from typing import BinaryIO, Dict, Iterator, NamedTuple, Optional, Union

SYNC_WORD = 0xEDA1DA01
_SYNC_BYTES = struct.pack(">I", SYNC_WORD)
_HEADER = struct.Struct(">Iqqii")  # sync, event number, timestamp, channel length, data length
# Sanity bounds: LCM's own limits are 63-byte channels and 256 MiB messages.
_MAX_CHANNEL = 4096
_MAX_DATA = 1 << 28

__all__ = ["SYNC_WORD", "Event", "LogReader", "Decoder", "read_events", "write_event"]


class Event(NamedTuple):
    event_number: int
    timestamp: int  # microseconds since the epoch (receive time)
    channel: str
    data: bytes


class LogReader:
    """Iterates the events of an LCM log file (a path or a binary file object)."""

    def __init__(self, source: Union[str, "os.PathLike", BinaryIO], chunk_size: int = 1 << 20):
        self._source = source
        self._chunk = chunk_size
        self.truncated = False  # the file ends inside an event
        self.warning: Optional[str] = None
        self.skipped_bytes = 0  # bytes skipped to find a sync word (corruption)
        self.events_read = 0

    def __iter__(self) -> Iterator[Event]:
        self.truncated, self.warning, self.skipped_bytes, self.events_read = False, None, 0, 0
        if hasattr(self._source, "read"):
            yield from self._iterate(self._source)
        else:
            with open(self._source, "rb") as f:
                yield from self._iterate(f)

    def _iterate(self, f: BinaryIO) -> Iterator[Event]:
        buf = bytearray()
        pos = 0  # start of unparsed data in buf
        offset = 0  # file offset of buf[0]
        eof = False

        def fill(need: int) -> bool:
            """Ensures len(buf) - pos >= need unless at EOF; returns whether it could."""
            nonlocal buf, pos, offset, eof
            while len(buf) - pos < need and not eof:
                if pos > 0:
                    offset += pos
                    del buf[:pos]
                    pos = 0
                data = f.read(max(self._chunk, need))
                if not data:
                    eof = True
                else:
                    buf += data
            return len(buf) - pos >= need

        while True:
            if not fill(_HEADER.size):
                if len(buf) - pos > 0:
                    self._truncate(offset + pos, "header")
                return
            sync, num, ts, clen, dlen = _HEADER.unpack_from(buf, pos)
            if sync != SYNC_WORD or not (0 <= clen <= _MAX_CHANNEL) or not (0 <= dlen <= _MAX_DATA):
                # Corruption: look for the next sync word.
                nxt = buf.find(_SYNC_BYTES, pos + 1)
                while nxt < 0 and not eof:
                    keep = len(buf) - 3  # a sync word may straddle the chunk boundary
                    self.skipped_bytes += keep - pos
                    pos = keep
                    fill(len(buf) - pos + self._chunk)
                    nxt = buf.find(_SYNC_BYTES, pos)
                if nxt < 0:
                    self.skipped_bytes += len(buf) - pos
                    self.warning = "no valid event after byte %d (%d bytes skipped)" % (offset + pos, self.skipped_bytes)
                    return
                self.skipped_bytes += nxt - pos
                pos = nxt
                continue
            total = _HEADER.size + clen + dlen
            if not fill(total):
                self._truncate(offset + pos, "body (%d of %d bytes present)" % (len(buf) - pos, total))
                return
            start = pos + _HEADER.size
            channel = bytes(buf[start:start + clen]).decode("utf-8", errors="replace")
            data = bytes(buf[start + clen:start + clen + dlen])
            pos += total
            self.events_read += 1
            yield Event(num, ts, channel, data)

    def _truncate(self, at: int, what: str) -> None:
        self.truncated = True
        self.warning = "log truncated: incomplete event %s at byte %d after %d complete events" % (
            what, at, self.events_read)


def read_events(path) -> "tuple[list, LogReader]":
    """All events of a file, and the reader (for truncated / warning)."""
    r = LogReader(path)
    return list(r), r


def write_event(f: BinaryIO, event_number: int, timestamp: int, channel: str, data: bytes) -> None:
    """Appends one event in the LCM log format (for tests and tools)."""
    ch = channel.encode("utf-8")
    f.write(_HEADER.pack(SYNC_WORD, event_number, timestamp, len(ch), len(data)))
    f.write(ch)
    f.write(data)


class Decoder:
    """Decodes message payloads with lcm-gen Python classes, matched by their 8-byte fingerprint,
    so it works whatever channel a message came on. By default it loads every type of the
    generated `qm` package (put <build>/python on sys.path first)."""

    def __init__(self, packages=("qm",)):
        self.types: Dict[bytes, type] = {}
        for p in packages:
            self.add_package(p)

    def add_package(self, name: str) -> None:
        mod = importlib.import_module(name)
        for attr in dir(mod):
            self.add_type(getattr(mod, attr))

    def add_type(self, cls) -> None:
        fp = getattr(cls, "_get_packed_fingerprint", None)
        if isinstance(cls, type) and callable(fp) and callable(getattr(cls, "decode", None)):
            self.types[fp()] = cls

    def type_of(self, data: bytes):
        return self.types.get(bytes(data[:8]))

    def decode(self, data: bytes):
        """The decoded message, or None if the type is unknown or the payload does not decode."""
        cls = self.type_of(data)
        if cls is None:
            return None
        try:
            return cls.decode(data)
        except Exception:  # noqa: BLE001 - a corrupt payload is reported as undecodable
            return None
