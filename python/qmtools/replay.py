#!/usr/bin/env python3
"""qm replay: play an LCM log onto a bus.

    ./qm replay run.lcmlog                          # speed 1 on a replay URL (printed), not the stack's
    ./qm replay run.lcmlog --speed 0                # as fast as possible (paced by --max-rate)
    ./qm replay run.lcmlog --start 2.5 --end 6 --loop
    ./qm replay run.lcmlog --include 'ROBOT_*' --exclude SIM_TRUTH --remap ROBOT_STATE=ROBOT_STATE_REPLAY
    ./qm replay run.lcmlog --url udpm://239.255.76.67:7667?ttl=0   # onto the live stack: say so

Safe by default:
  * the URL is DEFAULT_REPLAY_URL (another port than the stack's), printed at start, unless --url;
  * the command channels JOINT_CMD, OPERATOR_CMD and DISTURBANCE are left out unless an --include
    pattern matches them (a replayed JOINT_CMD would drive a HAL listening on that bus).

Clock (--clock): "receive" (default for logs without ROBOT_STATE) schedules events by the log's
receive timestamps; "utime" (the default when the log has ROBOT_STATE) by the robot clock:
a message with a seq at its utime (the ROBOT_STATE utime of that seq), any other message with the
ROBOT_STATE received last before it. Lockstep runs do not run at wall-clock rate, so "utime"
replays them at the robot's own rate (1 kHz at speed 1). Events keep the log's order either way.
--start/--end select a window on that clock [s]: robot time for utime, seconds since the first
event for receive.

Keys when stdin is a terminal: space pause/resume, s (or .) one event while paused,
right/left seek +-1 s, up/down seek +-10 s, + / - speed x2 / /2, q quit.

At the end it prints what it sent per channel and how late the sends were against the schedule
(p50 / p99 / max). A truncated or corrupt log is replayed up to the damage, its byte offset named.
"""

import argparse
import bisect
import fnmatch
import os
import select
import sys
import time

from qmtools.paths import build_dir, use_build_dir
from qmtools.spy import stack_url

# Another port than the stack's (7667), so that a replay never reaches a running stack by accident.
DEFAULT_REPLAY_URL = "udpm://239.255.76.67:7668?ttl=0"
COMMAND_CHANNELS = ("JOINT_CMD", "OPERATOR_CMD", "DISTURBANCE")
INTERNAL_CHANNELS = ("LCM_SELF_TEST",)


class ReplayError(Exception):
    pass


class ScheduledEvent:
    __slots__ = ("t", "channel", "out_channel", "data")

    def __init__(self, t, channel, out_channel, data):
        self.t = t  # schedule time on the chosen clock [us]
        self.channel = channel
        self.out_channel = out_channel
        self.data = data


def channel_filter(includes=(), excludes=()):
    """A predicate on channel names: the includes (all if none), minus the excludes, minus the
    command channels unless an include matches them."""
    includes, excludes = list(includes), list(excludes)

    def keep(ch):
        if ch in INTERNAL_CHANNELS:
            return False
        included = any(fnmatch.fnmatchcase(ch, p) for p in includes)
        if includes and not included:
            return False
        if ch in COMMAND_CHANNELS and not included:
            return False
        return not any(fnmatch.fnmatchcase(ch, p) for p in excludes)
    return keep


def parse_remaps(remaps):
    out = {}
    for r in remaps or ():
        old, sep, new = r.partition("=")
        if not sep or not old or not new:
            raise ReplayError("bad --remap %r: expected OLD=NEW" % r)
        out[old] = new
    return out


def load(path, clock="auto", start=None, end=None, keep=None, remap=None):
    """The events of a log to replay, in log order, with their schedule times [us]; the clock used
    and the reader (warning: damage and its byte offset)."""
    from qmtools.lcmlog import LogReader
    import struct
    seq_at = struct.Struct(">q")
    reader = LogReader(path)
    events = list(reader)
    reader_warning = reader.warning
    if not events:
        raise ReplayError("%s holds no event%s" % (path, " (%s)" % reader_warning if reader_warning else ""))
    has_state = any(e.channel == "ROBOT_STATE" for e in events)
    if clock == "auto":
        clock = "utime" if has_state else "receive"
    if clock == "utime" and not has_state:
        raise ReplayError("--clock utime needs ROBOT_STATE in the log; use --clock receive")
    times = []
    if clock == "receive":
        t0 = events[0].timestamp
        times = [e.timestamp - t0 for e in events]
    else:
        # utime of a seq message: its second int64 (seq first, then utime) in every qm type with a
        # seq; found by the generated types' field names.
        from qmtools.lcmlog import Decoder
        dec = Decoder()
        with_utime = {fp for fp, cls in dec.types.items()
                      if list(getattr(cls, "__slots__", ()))[:2] == ["seq", "utime"]}
        current = None
        for e in events:
            t = None
            if e.data[:8] in with_utime and len(e.data) >= 24:
                t = seq_at.unpack_from(e.data, 16)[0]
                if e.channel == "ROBOT_STATE":
                    current = t
            if t is None or current is None:
                t = current
            times.append(t)
        first = next(t for t in times if t is not None)
        times = [first if t is None else t for t in times]
        # Keep the schedule monotonic: a message is never sent before one logged ahead of it.
        for i in range(1, len(times)):
            if times[i] < times[i - 1]:
                times[i] = times[i - 1]
    remap = remap or {}
    keep = keep or channel_filter()
    lo = None if start is None else start * 1e6
    hi = None if end is None else end * 1e6
    out = []
    for e, t in zip(events, times):
        if (lo is not None and t < lo) or (hi is not None and t > hi):
            continue
        if not keep(e.channel):
            continue
        out.append(ScheduledEvent(t, e.channel, remap.get(e.channel, e.channel), e.data))
    return out, clock, reader_warning


class Player:
    """Sends events at schedule/speed; pause, step, seek and speed changes by key or by call.

    publish(channel, data) sends; clock() is monotonic seconds; sleep(s) waits (or waits for a
    key: wait(s) returns early when a key is pending)."""

    def __init__(self, events, publish, speed=1.0, loops=1, clock=time.monotonic, keys=None, status=None,
                 sleep=time.sleep, max_rate=0.0, spin_s=0.002):
        if not events:
            raise ReplayError("nothing to replay: the filters and the window leave no event")
        self.events = events
        self.times = [e.t for e in events]
        self.publish = publish
        self.speed = speed
        self.loops = loops  # 0: forever
        self.clock = clock
        self.sleep = sleep
        self.spin_s = spin_s
        self.min_gap = 1.0 / max_rate if max_rate > 0 else 0.0
        self.last_send = 0.0
        self.keys = keys  # a KeyReader or None
        self.status = status or (lambda text: None)
        self.paused = False
        self.quit = False
        self.i = 0
        self.loop = 0
        self.sent = {}
        self.lateness = []  # send time - schedule time [s], per event sent on schedule
        self._origin()

    def _origin(self):
        """Schedules the events from self.i on, from now."""
        self.wall0 = self.clock()
        self.t0 = self.times[self.i] if self.i < len(self.times) else 0

    def target(self, i):
        return self.wall0 + (self.times[i] - self.t0) / 1e6 / self.speed

    def seek(self, dt_s):
        """Moves by dt_s on the log's clock from the next event's time."""
        here = self.times[min(self.i, len(self.times) - 1)]
        self.i = min(len(self.times) - 1, max(0, bisect.bisect_left(self.times, here + dt_s * 1e6)))
        self._origin()
        self.status("seek to %.3f s" % (self.times[self.i] / 1e6))

    def set_speed(self, speed):
        if self.speed > 0 and speed > 0:
            self.speed = speed
            self._origin()
            self.status("speed %g" % speed)

    def toggle_pause(self):
        self.paused = not self.paused
        if not self.paused:
            self._origin()
        self.status("paused at %.3f s (space: resume, s: step)" % (self.times[min(self.i, len(self.times) - 1)] / 1e6)
                    if self.paused else "resumed")

    def step(self):
        if self.paused and self.i < len(self.events):
            e = self.events[self.i]
            self._send(e)
            self.status("step: %s at %.6f s" % (e.channel, e.t / 1e6))
            self.i += 1

    def on_key(self, k):
        if k in ("q", "\x03"):
            self.quit = True
        elif k == " ":
            self.toggle_pause()
        elif k in ("s", "."):
            self.step()
        elif k == "RIGHT":
            self.seek(1.0)
        elif k == "LEFT":
            self.seek(-1.0)
        elif k == "UP":
            self.seek(10.0)
        elif k == "DOWN":
            self.seek(-10.0)
        elif k == "+":
            self.set_speed(self.speed * 2)
        elif k == "-":
            self.set_speed(self.speed / 2)

    def _send(self, e):
        self.publish(e.out_channel, e.data)
        self.sent[e.out_channel] = self.sent.get(e.out_channel, 0) + 1

    def _wait_until(self, target):
        """Waits until target; returns False early if a key came. Sleeps while the target is more
        than spin_s away, then spins: on a shared 2-core VM a 0.5 ms sleep overshoots by 0.1 ms
        typically and 2.3 ms at p99 (measured), which a 1 kHz schedule cannot absorb."""
        clock = self.clock
        while True:
            left = target - clock()
            if left <= 0:
                return True
            if left > self.spin_s:
                nap = left - self.spin_s
                if self.keys is not None:
                    if self.keys.wait(nap):
                        return False
                else:
                    self.sleep(nap)
                continue
            if self.keys is not None and self.keys.pending():
                return False
            while clock() < target:
                pass
            return True

    def _keys(self):
        if self.keys is not None:
            for k in self.keys.read():
                self.on_key(k)

    def run(self):
        n = len(self.events)
        while not self.quit:
            while self.i < n and not self.quit:
                if self.keys is not None and (self.paused or self.keys.pending()):
                    self._keys()
                    if self.paused:
                        self.keys.wait(0.1)
                        continue
                    if self.quit or self.i >= n:
                        break
                if self.speed > 0:
                    target = self.target(self.i)
                    if not self._wait_until(target):
                        continue  # a key: handle it, then recompute
                    # Lateness: when the event is handed to LCM, against its schedule.
                    self.lateness.append(self.clock() - target)
                    self._send(self.events[self.i])
                else:
                    if self.min_gap > 0:  # speed 0 with --max-rate: back to back, at most that rate
                        self._wait_until(self.last_send + self.min_gap)
                        self.last_send = self.clock()
                    self._send(self.events[self.i])
                self.i += 1
            self.loop += 1
            if self.quit or (self.loops and self.loop >= self.loops):
                break
            self.i = 0
            self._origin()
        return self


class KeyReader:
    """Single keys from a terminal in cbreak mode (restored on close); arrows as UP/DOWN/LEFT/RIGHT."""

    def __init__(self, stream):
        import termios
        import tty
        self.fd = stream.fileno()
        self.saved = termios.tcgetattr(self.fd)
        tty.setcbreak(self.fd)

    def close(self):
        import termios
        termios.tcsetattr(self.fd, termios.TCSADRAIN, self.saved)

    def pending(self):
        return bool(select.select([self.fd], [], [], 0)[0])

    def wait(self, timeout):
        return bool(select.select([self.fd], [], [], max(0.0, timeout))[0])

    def read(self):
        keys = []
        while self.pending():
            b = os.read(self.fd, 16).decode("utf-8", "replace")
            if not b:
                break
            i = 0
            while i < len(b):
                if b.startswith("\x1b[", i) and i + 2 < len(b):
                    keys.append({"A": "UP", "B": "DOWN", "C": "RIGHT", "D": "LEFT"}.get(b[i + 2], "ESC"))
                    i += 3
                else:
                    keys.append(b[i])
                    i += 1
        return keys


def percentile(values, q):
    s = sorted(values)
    return s[min(len(s) - 1, int(q * (len(s) - 1) + 0.5))] if s else float("nan")


def main(argv=None):
    p = argparse.ArgumentParser(prog="qm replay", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", help="LCM log file")
    p.add_argument("--build-dir", default=str(build_dir()), help="build whose python/ holds the generated qm types")
    p.add_argument("--url", help="LCM URL to replay onto (default: %s, not the stack's)" % DEFAULT_REPLAY_URL)
    p.add_argument("--speed", type=float, default=1.0, help="1: the log's rate; 2: twice as fast; 0: as fast as possible")
    p.add_argument("--max-rate", type=float, default=20000.0, metavar="HZ",
                   help="with --speed 0: at most HZ events per second (default 20000; 0: no limit). Unpaced, "
                        "Python sends faster than a C receiver (lcm-logger) dispatches on a 2-core machine, and "
                        "LCM drops what its receive queue cannot hold (measured: 822 of 6000 arrived unpaced, "
                        "all at 50000/s)")
    p.add_argument("--spin-ms", type=float, default=2.0, metavar="MS",
                   help="busy-wait the last MS before each event instead of sleeping (default 2: at 1 kHz the "
                        "replay then spins one core; 0: sleep only, cheaper and less punctual)")
    p.add_argument("--loop", type=int, nargs="?", const=0, default=1, metavar="N",
                   help="play N times (--loop alone: until stopped)")
    p.add_argument("--start", type=float, metavar="S", help="window start [s] on the clock")
    p.add_argument("--end", type=float, metavar="S", help="window end [s] on the clock")
    p.add_argument("--clock", choices=("auto", "utime", "receive"), default="auto",
                   help="schedule by robot time (utime) or by the log's receive timestamps (default: utime "
                        "when the log has ROBOT_STATE)")
    p.add_argument("--include", action="append", default=[], metavar="GLOB",
                   help="only channels matching (repeatable); also the way to replay JOINT_CMD, OPERATOR_CMD, DISTURBANCE")
    p.add_argument("--exclude", action="append", default=[], metavar="GLOB", help="leave out channels matching (repeatable)")
    p.add_argument("--remap", action="append", default=[], metavar="OLD=NEW", help="publish channel OLD as NEW (repeatable)")
    p.add_argument("--no-keys", action="store_true", help="ignore the terminal's keys even when interactive")
    p.add_argument("--json", action="store_true", help="print the end report as JSON")
    p.add_argument("-q", "--quiet", action="store_true", help="no start line")
    args = p.parse_args(argv)
    try:
        return _run(args)
    except ReplayError as e:
        print("qm replay: error: %s" % e, file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


def _run(args):
    use_build_dir(args.build_dir)
    if not os.path.isfile(args.file):
        raise ReplayError("no such file: %s" % args.file)
    if args.speed < 0:
        raise ReplayError("--speed must be >= 0, not %g" % args.speed)
    if args.spin_ms < 0:
        raise ReplayError("--spin-ms must be >= 0")
    if args.max_rate < 0:
        raise ReplayError("--max-rate must be >= 0")
    if args.loop < 0:
        raise ReplayError("--loop must be >= 0")
    if args.start is not None and args.end is not None and args.end < args.start:
        raise ReplayError("--end (%g) is before --start (%g)" % (args.end, args.start))
    remap = parse_remaps(args.remap)
    events, clock, warning = load(args.file, args.clock, args.start, args.end,
                                  channel_filter(args.include, args.exclude), remap)
    if warning:
        print("qm replay: WARNING: %s (replaying up to there)" % warning, file=sys.stderr)
    url = args.url or DEFAULT_REPLAY_URL
    import lcm
    try:
        lc = lcm.LCM(url)
    except Exception as e:  # noqa: BLE001
        raise ReplayError("cannot open LCM at %s: %s" % (url, e))
    channels = sorted({e.out_channel for e in events})
    if not args.quiet:
        note = " (the stack's URL)" if url == stack_url() else ""
        print("qm replay: %d events on %d channels (%s), clock %s, speed %g, onto %s%s" % (
            len(events), len(channels), ", ".join(channels), clock, args.speed, url, note), file=sys.stderr)
        left_out = [c for c in COMMAND_CHANNELS if not any(e.channel == c for e in events)]
        if left_out and not args.include:
            print("qm replay: command channels left out: %s (--include to replay them)" % ", ".join(left_out),
                  file=sys.stderr)
    keys = None
    if not args.no_keys and sys.stdin.isatty():
        keys = KeyReader(sys.stdin)
    try:
        player = Player(events, lc.publish, args.speed, args.loop, keys=keys, max_rate=args.max_rate,
                        spin_s=args.spin_ms / 1e3,
                        status=lambda t: print("qm replay: " + t, file=sys.stderr))
        player.run()
    finally:
        if keys is not None:
            keys.close()
    late = player.lateness
    report = {"url": url, "clock": clock, "speed": args.speed, "loops": player.loop, "sent": player.sent,
              "events_sent": sum(player.sent.values()),
              "lateness_ms": {"p50": percentile(late, 0.5) * 1e3, "p99": percentile(late, 0.99) * 1e3,
                              "max": max(late) * 1e3} if late else None,
              "log_warning": warning}
    if args.json:
        import json
        print(json.dumps(report, indent=1))
    else:
        print("sent %d events (%s)" % (report["events_sent"], ", ".join("%s %d" % kv for kv in sorted(player.sent.items()))))
        if late:
            print("send lateness against the schedule: p50 %.3f ms, p99 %.3f ms, max %.3f ms" % (
                report["lateness_ms"]["p50"], report["lateness_ms"]["p99"], report["lateness_ms"]["max"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
