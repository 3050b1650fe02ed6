"""Reading LCM event logs (what lcm-logger and qm_supervisor write), with qm's reporting of
truncated and corrupt logs.

    from qmtools.lcmlog import LogReader, Decoder
    log = LogReader("run.lcmlog")
    dec = Decoder()                      # the generated qm.*_t types, matched by fingerprint
    for ev in log:                       # Event(event_number, timestamp, channel, data)
        msg = dec.decode(ev.data)        # a qm.*_t instance, or None for an unknown type
    if log.warning: print(log.warning)   # truncated last event, or corrupt bytes skipped

Each event on disk is, big-endian:
    uint32 sync word 0xEDA1DA01, int64 event number, int64 timestamp [us],
    int32 channel length, int32 data length, channel bytes, data bytes.

Two readers, one interface:

* "lcm": the lcm wheel's lcm.EventLog (C, the reference implementation) does the reading. It
  cannot report what qm needs by itself: at a truncated last event it just stops (as at the end
  of the file), it skips garbage before a sync word without saying so, and at a header with an
  impossible channel length it stops for good, dropping everything after it. So qm checks it:
  every event's start offset (tell() after it, minus its size) must be where the previous one
  ended, otherwise the gap is counted in `skipped_bytes` with its offset; and when EventLog
  stops before the end of the file, qm's own parser takes over from the end of the last good
  event, to report the truncation with its byte offset or to resync after the corrupt region.
* "python": qm's own parser (struct over a buffer): for file objects, for the rest of a log
  after EventLog stopped early, and when the lcm wheel is not installed.

The default, backend="auto", is "python". lcm.EventLog (lcm 1.5 wheel) dies with SIGSEGV on
some corrupt logs (a 319-byte one found by qmtools.fuzz_log, tests/fuzz/corpus/log_reader/
crash-lcm-eventlog-segv.lcmlog): a crash takes the whole tool down, while qm's parser reports
and resyncs, at about the same speed. "lcm" stays available for comparisons.
EventLog prints "Log event has invalid channel length" to stderr where it stops at a bad header.

Speed, a 46 MB log of `./qm experiment ee_push` (60787 events), best of 5 on a loaded 2-core
machine: "lcm" 0.53 s (116k events/s), "python" 0.57-0.61 s, a bare EventLog loop with no checks
0.35 s: the per-event Python work (generator, Event tuple) dominates either way.

A truncated last event (e.g. a writer killed mid-write) is reported through `truncated` and
`warning` after iteration, with the byte offset at which the incomplete event starts; the events
before it are returned normally and iteration never raises. Garbage between events is skipped by
searching for the next sync word, counted in `skipped_bytes`, its offset(s) in `corrupt_regions`.
"""

import importlib
import os
import struct
from typing import BinaryIO, Dict, Iterator, List, NamedTuple, Optional, Tuple, Union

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


def _lcm_eventlog():
    try:
        import lcm
        return lcm.EventLog
    except ImportError:
        return None


class LogReader:
    """Iterates the events of an LCM log file (a path or a binary file object).

    backend: "auto" (= "python", qm's parser), "lcm" (lcm.EventLog: paths only; it crashes on
    some corrupt logs) or "python"; chunk_size: read size of qm's parser."""

    def __init__(self, source: Union[str, "os.PathLike", BinaryIO], chunk_size: int = 1 << 20,
                 backend: str = "auto"):
        if backend not in ("auto", "lcm", "python"):
            raise ValueError("backend must be 'auto', 'lcm' or 'python', not %r" % (backend,))
        is_file = hasattr(source, "read")
        if backend == "auto":
            backend = "python"  # lcm.EventLog crashes on some corrupt logs: see the module docstring
        elif backend == "lcm":
            if is_file:
                raise ValueError("backend 'lcm' reads paths only, not file objects")
            if _lcm_eventlog() is None:
                raise ImportError("backend 'lcm' needs the lcm wheel (tools/setup/python-requirements.txt)")
        self.backend = backend
        self._source = source
        self._chunk = chunk_size
        self.truncated = False  # the file ends inside an event
        self.warning: Optional[str] = None
        self.skipped_bytes = 0  # bytes skipped to find a sync word (corruption)
        self.corrupt_regions: List[Tuple[int, int]] = []  # (file offset, length) of each skipped region
        self.events_read = 0

    def __iter__(self) -> Iterator[Event]:
        self.truncated, self.warning, self.skipped_bytes, self.events_read = False, None, 0, 0
        self.corrupt_regions = []
        if hasattr(self._source, "read"):
            yield from self._iterate(self._source, 0)
        elif self.backend == "lcm":
            yield from self._iterate_eventlog(os.fspath(self._source))
        else:
            with open(self._source, "rb") as f:
                yield from self._iterate(f, 0)

    def _skipped(self, at: int, n: int) -> None:
        if n <= 0:
            return
        self.skipped_bytes += n
        if self.corrupt_regions and sum(self.corrupt_regions[-1]) == at:
            a, m = self.corrupt_regions[-1]
            self.corrupt_regions[-1] = (a, m + n)
        else:
            self.corrupt_regions.append((at, n))
        self.warning = "%d corrupt bytes skipped (first at byte %d)" % (self.skipped_bytes, self.corrupt_regions[0][0])

    def _iterate_eventlog(self, path: str) -> Iterator[Event]:
        log = _lcm_eventlog()(path, "r")
        try:
            pos = 0  # end of the last good event: where the next one must start
            header = _HEADER.size
            channel_size = {}  # channel -> header + channel bytes (channels repeat: computed once)
            read, tell = log.read_next_event, log.tell
            while True:
                try:
                    ev = read()
                except (UnicodeDecodeError, ValueError):  # a channel name that is not UTF-8
                    ev = None
                if ev is None:
                    break
                channel, data = ev.channel, ev.data
                size = channel_size.get(channel)
                if size is None:
                    size = channel_size[channel] = header + len(channel.encode("utf-8"))
                end = tell()
                start = end - size - len(data)
                if start != pos:
                    if start < pos:  # cannot happen with a sane reader; let qm's parser judge
                        break
                    # EventLog's tell() can run past the event it returned (seen before a
                    # partial event at the end of the file, found by qmtools.fuzz_log): the gap
                    # ends where this event's header really is.
                    start = self._header_before(path, pos, start, ev, len(channel.encode("utf-8")))
                    end = start + size + len(data)
                    self._skipped(pos, start - pos)
                pos = end
                self.events_read += 1
                yield Event(ev.eventnum, ev.timestamp, channel, data)
        finally:
            log.close()
        # EventLog stops silently at a truncated event and at an impossible header: whatever
        # follows the last good event is qm's parser's to report (or resync through).
        if os.path.getsize(path) > pos:
            with open(path, "rb") as f:
                f.seek(pos)
                yield from self._iterate(f, pos)

    @staticmethod
    def _header_before(path: str, lo: int, hi: int, ev, channel_bytes: int) -> int:
        """The offset in [lo, hi] of the last copy of `ev`'s header (hi if there is none)."""
        header = _HEADER.pack(SYNC_WORD, ev.eventnum, ev.timestamp, channel_bytes, len(ev.data))
        with open(path, "rb") as f:
            f.seek(lo)
            raw = f.read(hi - lo + len(header))
        at = raw.rfind(header)
        return lo + at if at >= 0 else hi

    def _iterate(self, f: BinaryIO, start_offset: int) -> Iterator[Event]:
        buf = bytearray()
        pos = 0  # start of unparsed data in buf
        offset = start_offset  # file offset of buf[0]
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
                    self._skipped(offset + pos, keep - pos)
                    pos = keep
                    fill(len(buf) - pos + self._chunk)
                    nxt = buf.find(_SYNC_BYTES, pos)
                if nxt < 0:
                    self._skipped(offset + pos, len(buf) - pos)
                    self.warning = "no valid event after byte %d (%d bytes skipped)" % (offset + pos, self.skipped_bytes)
                    return
                self._skipped(offset + pos, nxt - pos)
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
        if self.skipped_bytes:
            self.warning += "; %d corrupt bytes skipped (first at byte %d)" % (
                self.skipped_bytes, self.corrupt_regions[0][0])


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
    generated `qm` package (<build>/python: on PYTHONPATH, or qmtools.paths.use_build_dir())."""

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
