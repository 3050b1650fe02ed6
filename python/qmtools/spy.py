#!/usr/bin/env python3
"""qm spy: a terminal view of an LCM bus (live) or of a log, per channel.

    ./qm spy                       # the live stack's bus ($LCM_DEFAULT_URL, else LCM's default URL)
    ./qm spy --url udpm://239.255.76.67:7951?ttl=0
    ./qm spy --log run.lcmlog      # the same table over a recorded log
    ./qm spy --once --duration 5 --json    # the table once, for scripts and tests
    ./qm spy --gui                 # the stock Java lcm-spy with qm's types (qmtools.spy_gui)

Per channel: the type (by the payload's fingerprint), count, rate over the last second and over
the whole run, interval mean / max / p99, bandwidth, age of the last message, decode errors;
for messages with a `seq` field: seq gaps and repeats and the latency from the ROBOT_STATE of the
same seq (JOINT_CMD's is the state->command latency); per process (HEARTBEAT): its state, status,
ticks and tick rate.

Every message is counted on arrival with little work (fingerprint, length, the int64 seq read
from its fixed offset); messages are decoded in full only at display rate (the selected channel's
last message) and HEARTBEAT (10 Hz per process) always.

Keys (interactive): up/down select a channel, Enter opens its last message (Enter again on an
array or struct expands it, Left/Backspace folds or goes back), / sets a filter on field names
(channel names in the table), p pauses the display, q quits.
"""

import argparse
import collections
import json
import math
import os
import select
import struct
import sys
import time

from qmtools.paths import build_dir, use_build_dir

# The stack's URL: what the C++ processes use (common/include/qm/common/lcm_url.hpp).
DEFAULT_LCM_URL = "udpm://239.255.76.67:7667?ttl=0"
STATE_CHANNEL = "ROBOT_STATE"
COMMAND_CHANNEL = "JOINT_CMD"
HEARTBEAT_CHANNEL = "HEARTBEAT"
INTERNAL_CHANNELS = {"LCM_SELF_TEST"}
HEARTBEAT_STATES = {0: "STARTING", 1: "RUNNING", 2: "DEGRADED", 3: "STOPPING", 4: "FAULT"}

_SEQ = struct.Struct(">q")
_RING = 4096  # intervals and latencies kept per channel for the percentiles (4 s at 1 kHz)
_SEQ_MASK = 8191  # ROBOT_STATE arrival times kept by seq for the latency join


def stack_url():
    """The URL the stack uses: $LCM_DEFAULT_URL if set, else LCM's default (as lcm_url.hpp)."""
    return os.environ.get("LCM_DEFAULT_URL") or DEFAULT_LCM_URL


class SpyError(Exception):
    """A problem with the user's input: printed as one line, exit code 2."""


def percentile(sorted_values, q):
    if not sorted_values:
        return float("nan")
    return sorted_values[min(len(sorted_values) - 1, int(q * (len(sorted_values) - 1) + 0.5))]


class _Ring:
    """The last _RING values (a list used as a ring: append is an index store)."""
    __slots__ = ("values", "i", "n")

    def __init__(self):
        self.values = [0.0] * _RING
        self.i = 0
        self.n = 0

    def add(self, v):
        self.values[self.i] = v
        self.i = (self.i + 1) % _RING
        if self.n < _RING:
            self.n += 1

    def sorted(self):
        return sorted(self.values[:self.n])


class TypeInfo:
    """What the hot path needs to know of a message type, worked out once per fingerprint."""

    def __init__(self, cls):
        self.cls = cls
        self.name = cls.__name__ if cls is not None else "?"
        slots = list(getattr(cls, "__slots__", ())) if cls is not None else []
        # All qm types with a seq have it first: an int64 right after the 8-byte fingerprint.
        self.has_seq = bool(slots) and slots[0] == "seq"
        self.fixed_size = None
        if cls is not None:
            try:
                default = cls()
                if _is_fixed(default):
                    self.fixed_size = len(default.encode())
            except Exception:  # noqa: BLE001 - a type we cannot instantiate is simply variable-size
                self.fixed_size = None


def _is_fixed(msg):
    """True if every field has a fixed encoded size (no strings, no variable-length arrays)."""
    def fixed(v):
        if isinstance(v, (str, bytes)):
            return False
        if isinstance(v, list):
            return bool(v) and all(fixed(x) for x in v)
        if hasattr(v, "__slots__"):
            return _is_fixed(v)
        return True
    return all(fixed(getattr(msg, s)) for s in msg.__slots__)


class ChannelStats:
    __slots__ = ("name", "count", "bytes", "first_t", "last_t", "recent", "intervals", "max_interval",
                 "last_data", "fp", "info", "seq_first", "seq_last", "seq_gaps", "seq_repeats",
                 "latency", "decode_errors", "unknown")

    def __init__(self, name):
        self.name = name
        self.count = 0
        self.bytes = 0
        self.first_t = self.last_t = None  # microseconds
        self.recent = collections.deque()  # arrival times of the last second
        self.intervals = _Ring()
        self.max_interval = 0
        self.last_data = None
        self.fp = None
        self.info = None
        self.seq_first = self.seq_last = None
        self.seq_gaps = 0  # seqs skipped (missing messages)
        self.seq_repeats = 0  # a seq at or below the last one (e.g. the HAL repeating state 0)
        self.latency = None  # _Ring of arrival - ROBOT_STATE arrival of the same seq [us]
        self.decode_errors = 0
        self.unknown = 0  # messages of no known type


class HeartbeatInfo:
    __slots__ = ("process", "last", "last_t", "first_ticks", "first_utime", "count")

    def __init__(self, process):
        self.process = process
        self.last = None
        self.last_t = None
        self.first_ticks = self.first_utime = None
        self.count = 0


class Monitor:
    """Counts every message (on_message) and summarizes at display rate (table, heartbeats)."""

    def __init__(self, decoder):
        self.decoder = decoder
        self.types = {}  # fingerprint -> TypeInfo
        self.channels = {}
        self.heartbeats = {}
        self.state_arrival = [(-1, 0)] * (_SEQ_MASK + 1)
        self.first_t = None
        self.last_t = None

    def _type(self, fp):
        info = self.types.get(fp)
        if info is None:
            info = self.types[fp] = TypeInfo(self.decoder.types.get(fp))
        return info

    def on_message(self, channel, data, t):
        """One message received at t [us]: the per-message work, kept small for 1 kHz channels."""
        st = self.channels.get(channel)
        if st is None:
            if channel in INTERNAL_CHANNELS:
                return
            st = self.channels[channel] = ChannelStats(channel)
            st.first_t = t
            if self.first_t is None:
                self.first_t = t
        self.last_t = t
        st.count += 1
        st.bytes += len(data)
        last = st.last_t
        if last is not None:
            dt = t - last
            st.intervals.add(dt)
            if dt > st.max_interval:
                st.max_interval = dt
        st.last_t = t
        st.last_data = data
        recent = st.recent
        recent.append(t)
        while recent[0] <= t - 1000000:
            recent.popleft()
        fp = data[:8]
        if fp != st.fp:
            st.fp = fp
            st.info = self._type(fp)
        info = st.info
        if info.cls is None:
            st.unknown += 1
            return
        if info.fixed_size is not None and len(data) != info.fixed_size:
            st.decode_errors += 1
            return
        if info.has_seq:
            if len(data) < 16:
                st.decode_errors += 1
                return
            seq = _SEQ.unpack_from(data, 8)[0]
            prev = st.seq_last
            if prev is None:
                st.seq_first = seq
            elif seq > prev + 1:
                st.seq_gaps += seq - prev - 1
            elif seq <= prev:
                st.seq_repeats += 1
            if prev is None or seq > prev:
                st.seq_last = seq
            if channel == STATE_CHANNEL:
                if prev is None or seq > prev:
                    self.state_arrival[seq & _SEQ_MASK] = (seq, t)
            else:
                s, ts = self.state_arrival[seq & _SEQ_MASK]
                if s == seq:
                    if st.latency is None:
                        st.latency = _Ring()
                    st.latency.add(t - ts)
        elif channel == HEARTBEAT_CHANNEL:
            self._heartbeat(st, data, t)

    def _heartbeat(self, st, data, t):
        try:
            h = st.info.cls.decode(data)
        except Exception:  # noqa: BLE001 - counted, not fatal
            st.decode_errors += 1
            return
        hb = self.heartbeats.get(h.process)
        if hb is None:
            hb = self.heartbeats[h.process] = HeartbeatInfo(h.process)
            hb.first_ticks, hb.first_utime = h.ticks, h.utime
        hb.last, hb.last_t = h, t
        hb.count += 1

    def decode_last(self, channel):
        """The channel's last message decoded (None if unknown or undecodable)."""
        st = self.channels.get(channel)
        if st is None or st.last_data is None or st.info is None or st.info.cls is None:
            return None
        try:
            return st.info.cls.decode(st.last_data)
        except Exception:  # noqa: BLE001
            return None

    def table(self, now):
        """One dict per channel (sorted by name): the figures of the table and of --json."""
        rows = []
        for name in sorted(self.channels):
            st = self.channels[name]
            span = (st.last_t - st.first_t) / 1e6 if st.count > 1 else 0.0
            recent = [x for x in st.recent if x > now - 1000000]
            iv = st.intervals.sorted()
            row = {
                "channel": name,
                "type": st.info.name if st.info else "?",
                "count": st.count,
                "rate_1s_hz": float(len(recent)),
                "rate_hz": (st.count - 1) / span if span > 0 else float("nan"),
                "interval_mean_ms": span * 1e3 / (st.count - 1) if st.count > 1 else float("nan"),
                "interval_max_ms": st.max_interval / 1e3 if st.count > 1 else float("nan"),
                "interval_p99_ms": percentile(iv, 0.99) / 1e3 if iv else float("nan"),
                "bandwidth_kBps": (st.bytes / span / 1e3) if span > 0 else float("nan"),
                "bytes": st.bytes,
                "age_s": (now - st.last_t) / 1e6,
                "decode_errors": st.decode_errors,
                "unknown_type": st.unknown,
                "seq_first": st.seq_first,
                "seq_last": st.seq_last,
                "seq_gaps": st.seq_gaps if st.seq_last is not None else None,
                "seq_repeats": st.seq_repeats if st.seq_last is not None else None,
                "latency_p50_ms": None,
                "latency_p99_ms": None,
                "latency_max_ms": None,
                "latency_samples": 0,
            }
            if st.latency is not None and st.latency.n:
                lat = st.latency.sorted()
                row.update(latency_p50_ms=percentile(lat, 0.5) / 1e3, latency_p99_ms=percentile(lat, 0.99) / 1e3,
                           latency_max_ms=lat[-1] / 1e3, latency_samples=st.latency.n)
            elif name == STATE_CHANNEL and st.seq_last is not None:
                row.update(latency_p50_ms=0.0, latency_p99_ms=0.0, latency_max_ms=0.0)
            rows.append(row)
        return rows

    def heartbeat_table(self, now):
        rows = []
        for name in sorted(self.heartbeats):
            hb = self.heartbeats[name]
            h = hb.last
            dt = (h.utime - hb.first_utime) / 1e6
            rows.append({
                "process": name, "pid": h.pid, "state": HEARTBEAT_STATES.get(h.state, str(h.state)),
                "status": h.status, "ticks": h.ticks,
                "tick_rate_hz": (h.ticks - hb.first_ticks) / dt if dt > 0 else float("nan"),
                "overruns": h.overruns, "timeouts": h.timeouts,
                "latency_p99_us": h.latency_p99_us, "loop_time_p99_us": h.loop_time_p99_us,
                "heartbeats": hb.count, "age_s": (now - hb.last_t) / 1e6,
                "counters": dict(zip(h.counter_name, h.counter_value)),
            })
        return rows


# --- formatting --------------------------------------------------------------------------------

def _num(v, fmt="%.1f", width=None):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        s = "-"
    else:
        s = fmt % v
    return s.rjust(width) if width else s


TABLE_HEADER = ("%-16s %-18s %9s %8s %8s %7s %7s %7s %8s %6s %4s %5s %13s" %
                ("channel", "type", "count", "Hz(1s)", "Hz", "dt avg", "dt max", "dt p99", "kB/s", "age",
                 "err", "gaps", "lat p50/p99"))


def table_lines(rows):
    out = [TABLE_HEADER]
    for r in rows:
        lat = "-"
        if r["latency_p50_ms"] is not None:
            lat = "%.2f/%.2f" % (r["latency_p50_ms"], r["latency_p99_ms"])
        gaps = "-" if r["seq_gaps"] is None else str(r["seq_gaps"])
        out.append("%-16s %-18s %9d %8s %8s %7s %7s %7s %8s %6s %4d %5s %13s" % (
            r["channel"][:16], r["type"][:18], r["count"], _num(r["rate_1s_hz"], "%.0f"), _num(r["rate_hz"], "%.1f"),
            _num(r["interval_mean_ms"], "%.2f"), _num(r["interval_max_ms"], "%.1f"),
            _num(r["interval_p99_ms"], "%.2f"), _num(r["bandwidth_kBps"], "%.1f"), _num(r["age_s"], "%.1f"),
            r["decode_errors"] + r["unknown_type"], gaps, lat))
    return out


def heartbeat_lines(rows):
    if not rows:
        return []
    out = ["%-12s %7s %-9s %10s %9s %8s %8s %8s  %s" % ("process", "pid", "state", "ticks", "ticks/s", "overruns",
                                                       "timeouts", "age", "status")]
    for r in rows:
        out.append("%-12s %7d %-9s %10d %9s %8d %8d %8s  %s" % (
            r["process"][:12], r["pid"], r["state"], r["ticks"], _num(r["tick_rate_hz"], "%.1f"), r["overruns"],
            r["timeouts"], _num(r["age_s"], "%.1f"), r["status"]))
    return out


def _short(v, max_items=6):
    if isinstance(v, float):
        return "%.6g" % v
    if isinstance(v, (list, tuple)):
        items = ", ".join(_short(x, max_items) for x in v[:max_items])
        return "[%s%s]" % (items, ", ...(%d)" % len(v) if len(v) > max_items else "")
    if isinstance(v, str):
        return repr(v)
    if hasattr(v, "__slots__"):
        return "{%s}" % ", ".join(v.__slots__)
    return str(v)


def field_rows(msg, expanded, name_filter=""):
    """The rows of a decoded message for the detail view: (path, depth, text, expandable).
    Arrays and nested structs show folded unless their path is in `expanded`; name_filter keeps
    the top-level fields whose name contains it (case-insensitive)."""
    rows = []

    def visit(path, label, v, depth):
        expandable = isinstance(v, (list, tuple)) or hasattr(v, "__slots__")
        rows.append((path, depth, "%s%s = %s" % ("  " * depth, label, _short(v)), expandable))
        if expandable and path in expanded:
            if isinstance(v, (list, tuple)):
                for i, x in enumerate(v):
                    visit("%s[%d]" % (path, i), "[%d]" % i, x, depth + 1)
            else:
                for s in v.__slots__:
                    visit(path + "." + s, s, getattr(v, s), depth + 1)

    f = name_filter.lower()
    for s in msg.__slots__:
        if f and f not in s.lower():
            continue
        visit(s, s, getattr(msg, s), 0)
    return rows


def _json_safe(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _json_safe(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_json_safe(x) for x in v]
    return v


# --- sources -----------------------------------------------------------------------------------

def feed_log(monitor, path):
    """Every event of a log into the monitor (times: the log's receive timestamps); returns the
    reader (warning / truncated: where the log is damaged, with its byte offset)."""
    from qmtools.lcmlog import LogReader
    reader = LogReader(path)
    on = monitor.on_message
    for ev in reader:
        on(ev.channel, ev.data, ev.timestamp)
    return reader


_KEY_POLL_S = 0.02  # how often a live view looks at the keyboard [s]
_MAX_LCM_FAILURES = 100  # handle_timeout errors in a row before spy gives up on the bus


class LiveBus:
    """An LCM subscription to every channel; pump() handles what is queued for up to timeout s."""

    def __init__(self, url, monitor):
        import lcm
        # A socket buffer that holds a burst while spy is descheduled (the kernel caps it at
        # net.core.rmem_max), as the stack's processes ask for (lcm_url.hpp with_receive_buffer).
        if url.startswith("udpm://") and "recv_buf_size=" not in url:
            url += ("&" if "?" in url else "?") + "recv_buf_size=4194304"
        try:
            self.lc = lcm.LCM(url)
        except Exception as e:  # noqa: BLE001 - the binding raises RuntimeError on a bad URL
            raise SpyError("cannot open LCM at %s: %s" % (url, e))
        self.monitor = monitor
        clock = time.monotonic_ns
        on = monitor.on_message

        def handler(channel, data):
            on(channel, data, clock() // 1000)

        self.sub = self.lc.subscribe(".*", handler)
        # LCM's default queue of 30 messages per subscription drops whatever arrives while the
        # handler is 30 behind (a few ms at 6 kHz): room for seconds of traffic instead.
        self.sub.set_queue_capacity(100000)

    def pump(self, timeout, extra_fds=()):
        """Handles messages until `timeout` s have passed; returns the extra fds that became readable
        (looked at every _KEY_POLL_S at most)."""
        # One call into LCM per message: handle_timeout waits and dispatches in C. A Python-level
        # select before each handle() doubled the main thread's calls and syscalls per message
        # (spy's CPU was at its 25 % target on the lockstep stack: docs/tools.md).
        clock = time.monotonic
        handle_timeout = self.lc.handle_timeout
        deadline = clock() + timeout
        next_key_poll = 0.0
        failures = 0
        while True:
            now = clock()
            left = deadline - now
            if left <= 0:
                return []
            if extra_fds:
                if now >= next_key_poll:
                    ready = select.select(extra_fds, [], [], 0)[0]
                    if ready:
                        return ready
                    next_key_poll = now + _KEY_POLL_S
                left = min(left, _KEY_POLL_S)
            try:
                handle_timeout(max(1, int(left * 1000)))
                failures = 0
            except OSError as e:
                # LCM returns -1 when a signal interrupts its wait. Ctrl-C: Python raises
                # KeyboardInterrupt at its next check, which the sleep makes here. A resized
                # terminal (SIGWINCH under curses): the wait goes on. Failing on every call is
                # the bus's error.
                time.sleep(0)
                failures += 1
                if failures >= _MAX_LCM_FAILURES:
                    raise SpyError("LCM failed %d times in a row: %s" % (failures, e)) from None


def now_us_live():
    return time.monotonic_ns() // 1000


# --- the curses view ---------------------------------------------------------------------------

class View:
    def __init__(self, monitor, source_text, live, warning=None):
        self.m = monitor
        self.source = source_text
        self.live = live
        self.warning = warning
        self.selected = 0
        self.detail = None  # channel name when the detail view is open
        self.field_cursor = 0
        self.expanded = set()
        self.filter = ""
        self.paused = False
        self.snapshot = None
        self.message = ""

    def now(self):
        return now_us_live() if self.live else (self.m.last_t or 0)

    def draw(self, scr):
        import curses
        if self.paused and self.snapshot is not None:
            rows, hbs = self.snapshot
        else:
            now = self.now()
            rows, hbs = self.m.table(now), self.m.heartbeat_table(now)
            self.snapshot = (rows, hbs)
        if self.detail is None and self.filter:
            rows = [r for r in rows if self.filter.lower() in r["channel"].lower()]
        scr.erase()
        h, w = scr.getmaxyx()

        def put(y, text, attr=0):
            if 0 <= y < h:
                try:
                    scr.addnstr(y, 0, text, w - 1, attr)
                except curses.error:
                    pass

        title = "qm spy  %s  %s%s" % (self.source, "[paused] " if self.paused else "",
                                      ("filter '%s'" % self.filter) if self.filter else "")
        put(0, title, curses.A_BOLD)
        y = 1
        if self.warning:
            put(y, "WARNING: " + self.warning, curses.A_BOLD)
            y += 1
        if self.detail is None:
            lines = table_lines(rows)
            put(y, lines[0], curses.A_UNDERLINE)
            y += 1
            self.selected = max(0, min(self.selected, len(rows) - 1))
            for i, line in enumerate(lines[1:]):
                put(y, line, curses.A_REVERSE if i == self.selected else 0)
                y += 1
            y += 1
            for i, line in enumerate(heartbeat_lines(hbs)):
                put(y, line, curses.A_UNDERLINE if i == 0 else 0)
                y += 1
            put(h - 1, "up/down select  Enter: last message  /: filter channels  p: pause  q: quit  " + self.message)
            self._rows = rows
        else:
            msg = self.m.decode_last(self.detail)
            st = self.m.channels.get(self.detail)
            put(y, "%s  (%s, %d messages)" % (self.detail, st.info.name if st and st.info else "?", st.count if st else 0),
                curses.A_UNDERLINE)
            y += 1
            if msg is None:
                put(y, "(not decodable: unknown type or corrupt payload)")
                self._fields = []
            else:
                self._fields = field_rows(msg, self.expanded, self.filter)
                self.field_cursor = max(0, min(self.field_cursor, len(self._fields) - 1))
                top = max(0, self.field_cursor - (h - y - 3))
                for i, (_, _, text, _) in enumerate(self._fields[top:top + h - y - 1]):
                    put(y, text, curses.A_REVERSE if top + i == self.field_cursor else 0)
                    y += 1
            put(h - 1, "up/down move  Enter: expand/fold  Left/Backspace: back  /: filter fields  p: pause  q: quit")
        scr.refresh()

    def key(self, scr, k):
        """Handles one key; returns False to quit."""
        import curses
        if k in (ord("q"), ord("Q")):
            return False
        if k == ord("p"):
            self.paused = not self.paused
        elif k == ord("/"):
            self.filter = self._prompt(scr, "filter: ")
        elif self.detail is None:
            if k == curses.KEY_UP:
                self.selected -= 1
            elif k == curses.KEY_DOWN:
                self.selected += 1
            elif k in (curses.KEY_ENTER, 10, 13, curses.KEY_RIGHT):
                rows = getattr(self, "_rows", [])
                if rows:
                    self.detail = rows[max(0, min(self.selected, len(rows) - 1))]["channel"]
                    self.field_cursor, self.expanded, self.filter = 0, set(), ""
        else:
            fields = getattr(self, "_fields", [])
            if k == curses.KEY_UP:
                self.field_cursor -= 1
            elif k == curses.KEY_DOWN:
                self.field_cursor += 1
            elif k == curses.KEY_NPAGE:
                self.field_cursor += 20
            elif k == curses.KEY_PPAGE:
                self.field_cursor -= 20
            elif k in (curses.KEY_ENTER, 10, 13, curses.KEY_RIGHT) and fields:
                path, _, _, expandable = fields[max(0, min(self.field_cursor, len(fields) - 1))]
                if expandable:
                    self.expanded.symmetric_difference_update({path})
            elif k in (curses.KEY_LEFT, curses.KEY_BACKSPACE, 127, 27):
                path = fields[self.field_cursor][0] if fields else None
                if k == curses.KEY_LEFT and path in self.expanded:
                    self.expanded.discard(path)
                else:
                    self.detail, self.filter = None, ""
        return True

    def _prompt(self, scr, label):
        import curses
        h, w = scr.getmaxyx()
        curses.echo()
        scr.nodelay(False)
        try:
            scr.addnstr(h - 1, 0, label.ljust(w - 1), w - 1)
            s = scr.getstr(h - 1, len(label), 40).decode("utf-8", "replace")
        except curses.error:
            s = ""
        finally:
            curses.noecho()
            scr.nodelay(True)
        return s.strip()


def run_curses(monitor, bus, source_text, warning, refresh_s):
    import curses

    def body(scr):
        curses.curs_set(0)
        scr.nodelay(True)
        scr.keypad(True)
        view = View(monitor, source_text, live=bus is not None, warning=warning)
        while True:
            view.draw(scr)
            if bus is not None:
                bus.pump(refresh_s, extra_fds=[sys.stdin.fileno()])
            else:
                select.select([sys.stdin.fileno()], [], [], refresh_s)
            while True:
                k = scr.getch()
                if k == -1:
                    break
                if not view.key(scr, k):
                    return

    curses.wrapper(body)


# --- main --------------------------------------------------------------------------------------

def main(argv=None):
    p = argparse.ArgumentParser(prog="qm spy", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--build-dir", default=str(build_dir()), help="build whose python/ holds the generated qm types")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--url", help="LCM URL to listen on (default: $LCM_DEFAULT_URL, else %s)" % DEFAULT_LCM_URL)
    src.add_argument("--log", metavar="FILE", help="read a log instead of a live bus")
    p.add_argument("--once", action="store_true", help="print the table once and exit (no curses)")
    p.add_argument("--duration", type=float, default=2.0, metavar="S",
                   help="with --once on a live bus: listen this long [s] (default 2)")
    p.add_argument("--json", action="store_true", help="with --once: print JSON (channels, heartbeats, cpu)")
    p.add_argument("--refresh", type=float, default=0.25, metavar="S", help="display period [s] (default 0.25)")
    p.add_argument("--gui", action="store_true", help="start the stock Java lcm-spy with qm's types instead")
    args = p.parse_args(argv)
    try:
        return _run(args)
    except SpyError as e:
        print("qm spy: error: %s" % e, file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


def _run(args):
    use_build_dir(args.build_dir)
    if args.gui:
        if args.log:
            raise SpyError("--gui shows a live bus; for a log, replay it (qm replay) and spy on the replay's URL")
        from qmtools import spy_gui
        return spy_gui.launch(args.build_dir, args.url or stack_url())
    if args.duration <= 0:
        raise SpyError("--duration must be > 0, not %g" % args.duration)
    if args.refresh <= 0:
        raise SpyError("--refresh must be > 0, not %g" % args.refresh)
    if args.json and not args.once:
        raise SpyError("--json needs --once")
    from qmtools.lcmlog import Decoder
    try:
        decoder = Decoder()
    except ImportError as e:
        raise SpyError("cannot import the generated qm types from %s/python (%s): build first" % (args.build_dir, e))
    monitor = Monitor(decoder)
    warning = None
    bus = None
    if args.log:
        if not os.path.isfile(args.log):
            raise SpyError("no such file: %s" % args.log)
        reader = feed_log(monitor, args.log)
        warning = reader.warning
        source = "log %s" % args.log
    else:
        url = args.url or stack_url()
        bus = LiveBus(url, monitor)
        source = url
    if not args.once:
        if not sys.stdin.isatty() or not sys.stdout.isatty():
            raise SpyError("the interactive view needs a terminal; use --once [--json] in scripts")
        run_curses(monitor, bus, source, warning, args.refresh)
        return 0
    wall0, cpu0 = time.monotonic(), time.process_time()
    if bus is not None:
        print("qm spy: listening on %s for %g s" % (source, args.duration), file=sys.stderr, flush=True)
        bus.pump(args.duration)
    wall, cpu = time.monotonic() - wall0, time.process_time() - cpu0
    now = now_us_live() if bus is not None else (monitor.last_t or 0)
    rows, hbs = monitor.table(now), monitor.heartbeat_table(now)
    if args.json:
        out = {"source": source, "channels": rows, "heartbeats": hbs,
               "duration_s": wall if bus is not None else ((monitor.last_t or 0) - (monitor.first_t or 0)) / 1e6,
               "cpu_fraction": cpu / wall if bus is not None and wall > 0 else None,
               "log_warning": warning}
        print(json.dumps(_json_safe(out), indent=1))
    else:
        print("source: %s" % source)
        for line in table_lines(rows):
            print(line)
        hl = heartbeat_lines(hbs)
        if hl:
            print()
            for line in hl:
                print(line)
        if bus is not None:
            print("\nlistened %.1f s, spy CPU %.1f %% of one core" % (wall, 100 * cpu / wall))
    if warning:
        print("WARNING: %s" % warning, file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
