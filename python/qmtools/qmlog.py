#!/usr/bin/env python3
"""qm log: inspect LCM logs (`./qm log summary <file>`, `./qm log dump <file> ...`,
`./qm log plot <file> CHANNEL.field[i] ... --out x.png`, `./qm log stats <file> CHANNEL.field[i] ...`:
qmtools.logplot).

Invoked as: python -m qmtools.qmlog --build-dir <build> <subcommand> ...
The messages are decoded with the generated qm.* Python types from <build>/python.
"""

import argparse
import math
import os
import re
import sys

from qmtools.lcmlog import Decoder, LogReader
from qmtools.paths import build_dir, use_build_dir


def _format_value(v, max_items=8):
    if isinstance(v, float):
        return "%.6g" % v
    if isinstance(v, (bytes, bytearray)):
        return "<%d bytes>" % len(v)
    if isinstance(v, (list, tuple)):
        items = [_format_value(x, max_items) for x in v[:max_items]]
        more = ", ...(%d)" % len(v) if len(v) > max_items else ""
        return "[" + ", ".join(items) + more + "]"
    if isinstance(v, str):
        return repr(v)
    if hasattr(v, "__slots__"):
        return "{" + ", ".join("%s=%s" % (k, _format_value(getattr(v, k), max_items)) for k in v.__slots__) + "}"
    return str(v)


def _make_decoder(build_dir):
    try:
        return Decoder()
    except ImportError as e:
        print("qmlog: warning: cannot import the generated qm types from %s/python (%s); "
              "messages are not decoded" % (build_dir, e), file=sys.stderr)
        return Decoder(packages=())


def cmd_summary(args):
    dec = _make_decoder(args.build_dir)
    reader = LogReader(args.file)
    chans = {}  # channel -> [count, first_ts, last_ts, type name, first_seq, last_seq, bytes]
    first_ts = last_ts = None
    for ev in reader:
        c = chans.get(ev.channel)
        if c is None:
            cls = dec.type_of(ev.data)
            c = chans[ev.channel] = [0, ev.timestamp, ev.timestamp, cls.__name__ if cls else "?", None, None, 0]
        c[0] += 1
        c[2] = ev.timestamp
        c[6] += len(ev.data)
        if first_ts is None:
            first_ts = ev.timestamp
        last_ts = ev.timestamp
        cls = dec.type_of(ev.data)
        if cls is not None and "seq" in getattr(cls, "__slots__", ()):
            msg = dec.decode(ev.data)
            if msg is not None:
                if c[4] is None:
                    c[4] = msg.seq
                c[5] = msg.seq
    total = sum(c[0] for c in chans.values())
    span = (last_ts - first_ts) / 1e6 if first_ts is not None else 0.0
    print("log:       %s (%d bytes)" % (args.file, os.path.getsize(args.file)))
    print("events:    %d on %d channels" % (total, len(chans)))
    print("time span: %.3f s" % span)
    if chans:
        w = max(len(k) for k in chans)
        print("%-*s  %10s  %10s  %-20s  %s" % (w, "channel", "count", "rate [Hz]", "type", "seq first..last"))
        for name in sorted(chans):
            n, t0, t1, tname, s0, s1, _ = chans[name]
            rate = (n - 1) / ((t1 - t0) / 1e6) if n > 1 and t1 > t0 else float("nan")
            seq = "%d..%d" % (s0, s1) if s0 is not None else "-"
            print("%-*s  %10d  %10s  %-20s  %s" % (w, name, n, "-" if math.isnan(rate) else "%.1f" % rate, tname, seq))
    if reader.warning:  # truncation and corrupt bytes skipped, with their byte offsets
        print("WARNING: " + reader.warning)
    return 0


def cmd_dump(args):
    dec = _make_decoder(args.build_dir)
    pattern = re.compile(args.channel) if args.channel else None
    fields = [f.strip() for f in args.fields.split(",")] if args.fields else None
    reader = LogReader(args.file)
    shown = 0
    t0 = None
    try:
        for ev in reader:
            if t0 is None:
                t0 = ev.timestamp
            if pattern and not pattern.fullmatch(ev.channel):
                continue
            if args.limit is not None and shown >= args.limit:
                break
            msg = dec.decode(ev.data)
            head = "%10.6f %-16s" % ((ev.timestamp - t0) / 1e6, ev.channel)
            if msg is None:
                body = "<undecoded %d bytes>" % len(ev.data)
            else:
                names = fields if fields else list(msg.__slots__)
                parts = []
                for n in names:
                    if hasattr(msg, n):
                        parts.append("%s=%s" % (n, _format_value(getattr(msg, n), args.max_items)))
                body = type(msg).__name__ + " " + " ".join(parts)
            print(head + " " + body)
            shown += 1
    except BrokenPipeError:  # `| head`
        sys.stderr.close()
        return 0
    if reader.warning:
        print("WARNING: " + reader.warning, file=sys.stderr)
    return 0


def main(argv=None):
    p = argparse.ArgumentParser(prog="qm log", description="Inspect an LCM log written by `qm run` or lcm-logger.")
    p.add_argument("--build-dir", default=str(build_dir()),
                   help="build directory whose python/ holds the generated qm types (default: $QM_BUILD_DIR or build/)")
    sub = p.add_subparsers(dest="command", metavar="<command>")
    s = sub.add_parser("summary", help="channels, counts, rates, time span, first/last seq",
                       description="Per channel: message count, rate, type, first/last seq; time span; truncation warning.")
    s.add_argument("file", help="LCM log file")
    s.set_defaults(func=cmd_summary)
    d = sub.add_parser("dump", help="decoded messages, one per line",
                       description="Decoded messages, one per line: time since the first event [s], channel, type, fields.")
    d.add_argument("file", help="LCM log file")
    d.add_argument("--channel", metavar="RE", help="only channels fully matching this regular expression")
    d.add_argument("--limit", type=int, metavar="N", help="at most N messages")
    d.add_argument("--fields", metavar="a,b", help="only these fields (default: all)")
    d.add_argument("--max-items", type=int, default=8, metavar="N", help="array elements shown (default 8)")
    d.set_defaults(func=cmd_dump)
    from qmtools import logplot
    pl = sub.add_parser("plot", help="time series of message fields to a PNG or a window",
                        description=logplot.__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    logplot.add_arguments(pl)
    pl.set_defaults(func=logplot.run)
    st = sub.add_parser("stats", help="count, mean, RMS, min, max of message fields over a window",
                        description="The series of `qm log plot`'s field specs, summarized over --start/--end.")
    logplot.add_stats_arguments(st)
    st.set_defaults(func=logplot.run_stats)
    args = p.parse_args(argv)
    if not args.command:
        p.print_help()
        return 2
    use_build_dir(args.build_dir)
    if not os.path.isfile(args.file):
        print("qmlog: no such file: %s" % args.file, file=sys.stderr)
        return 2
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
