"""qm log plot: time series of message fields from an LCM log, to a PNG or a window; and qm log
stats: the same series' count, mean, RMS, min and max over a window, as a table.

    ./qm log plot run.lcmlog ROBOT_STATE.q[12] JOINT_CMD.tau_ff[12] --out arm.png
    ./qm log plot run.lcmlog "SIM_TRUTH.ee_position[0],PROXY.p[0]" "PROXY.tau[0:6]" --start 2.5 --end 6
    ./qm log stats run.lcmlog PROXY.tau[0] WBC_DEBUG.stance_wrench[0] --start 3.0 --end 3.5

Each positional argument is one axis (subplot); specs joined by commas share that axis. A spec is
CHANNEL.field, then any number of [i] (one element) or [a:b] (a range, one line per element);
an array field without an index plots every element. Nested fields: CHANNEL.field[i][j].

Time, by default the log's robot clock ("utime"): a message with a seq is placed at its utime
(the ROBOT_STATE utime of that seq); any other message (HEARTBEAT, OPERATOR_CMD...) at its receive
time mapped onto the robot clock through the ROBOT_STATE received last before it. With
--clock receive: the receive timestamps, in seconds from the log's first event. --start/--end
select a window on that clock [s].

Without --out the plot opens in a window where a display exists ($DISPLAY); matplotlib's Agg
backend renders the PNG headless. A truncated or corrupt log is plotted up to the damage, with
the byte offset named on stderr.
"""

import math
import os
import re
import sys

_SPEC = re.compile(r"^([A-Za-z0-9_\-./]+?)\.([A-Za-z_][A-Za-z0-9_]*)((?:\[[^\]]*\])*)$")
_INDEX = re.compile(r"\[([^\]]*)\]")


class PlotError(Exception):
    pass


class Spec:
    """CHANNEL.field[...]: the channel, the field, and the index steps (int or slice)."""

    def __init__(self, text):
        m = _SPEC.match(text.strip())
        if not m:
            raise PlotError("bad field spec %r: expected CHANNEL.field, CHANNEL.field[i] or CHANNEL.field[a:b]" % text)
        self.text = text.strip()
        self.channel, self.field = m.group(1), m.group(2)
        self.steps = []
        for part in _INDEX.findall(m.group(3)):
            part = part.strip()
            try:
                if ":" in part:
                    a, b = part.split(":", 1)
                    self.steps.append(slice(int(a) if a.strip() else None, int(b) if b.strip() else None))
                else:
                    self.steps.append(int(part))
            except ValueError:
                raise PlotError("bad index [%s] in %r: an integer or a range a:b" % (part, text))

    def labels_and_getter(self, sample):
        """Checks the spec against one decoded message; returns [(label, getter(msg) -> float)]."""
        if not hasattr(sample, self.field):
            raise PlotError("%s: type %s has no field '%s' (fields: %s)" % (
                self.text, type(sample).__name__, self.field, ", ".join(sample.__slots__)))
        out = []

        def expand(value, path, label):
            # path: the index chain so far; expands the remaining steps, then whole arrays.
            depth = len(path)
            if depth < len(self.steps):
                step = self.steps[depth]
                if not isinstance(value, (list, tuple)):
                    raise PlotError("%s: %s is not an array" % (self.text, label))
                if isinstance(step, int):
                    if not -len(value) <= step < len(value):
                        raise PlotError("%s: index %d out of range: %s has %d elements" % (
                            self.text, step, label, len(value)))
                    expand(value[step], path + [step], "%s[%d]" % (label, step))
                else:
                    idx = range(len(value))[step]
                    if not idx:
                        raise PlotError("%s: the range selects nothing of %s (%d elements)" % (
                            self.text, label, len(value)))
                    for i in idx:
                        expand(value[i], path + [i], "%s[%d]" % (label, i))
                return
            if isinstance(value, (list, tuple)):
                if not value:
                    raise PlotError("%s: %s is an empty array" % (self.text, label))
                for i, x in enumerate(value):
                    expand(x, path + [i], "%s[%d]" % (label, i))
                return
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise PlotError("%s: %s is not a number (%s)" % (self.text, label, type(value).__name__))
            field, chain = self.field, tuple(path)

            def get(msg, field=field, chain=chain):
                try:
                    v = getattr(msg, field)
                    for i in chain:
                        v = v[i]
                    return float(v)
                except (IndexError, TypeError, ValueError):  # a variable-length array that shrank
                    return float("nan")
            out.append((label, get))

        expand(getattr(sample, self.field), [], "%s.%s" % (self.channel, self.field))
        return out


def parse_axes(groups):
    return [[Spec(s) for s in g.split(",") if s.strip()] for g in groups]


def collect(path, axes, clock="utime", start=None, end=None):
    """Reads the log once: {spec text: (times [s], {label: values})} and the reader."""
    from qmtools.lcmlog import Decoder, LogReader
    dec = Decoder()
    wanted = {}
    for specs in axes:
        for s in specs:
            wanted.setdefault(s.channel, []).append(s)
    series = {}  # spec.text -> [times, [(label, getter, values)]]
    checked = {}
    reader = LogReader(path)
    state_map = None  # (receive ts, utime) of the last ROBOT_STATE
    t0_receive = None
    channels = set()
    for ev in reader:
        if t0_receive is None:
            t0_receive = ev.timestamp
        channels.add(ev.channel)
        is_state = ev.channel == "ROBOT_STATE"
        specs = wanted.get(ev.channel)
        if not specs and not (is_state and clock == "utime"):
            continue
        msg = dec.decode(ev.data)
        if msg is None:
            continue
        if is_state:
            state_map = (ev.timestamp, msg.utime)
        if not specs:
            continue
        if clock == "receive":
            t = (ev.timestamp - t0_receive) / 1e6
        elif hasattr(msg, "seq") and hasattr(msg, "utime"):
            t = msg.utime / 1e6
        elif state_map is not None:
            t = (state_map[1] + ev.timestamp - state_map[0]) / 1e6
        else:
            continue  # before the first ROBOT_STATE: no robot time yet
        if (start is not None and t < start) or (end is not None and t > end):
            continue
        for s in specs:
            entry = series.get(s.text)
            if entry is None:
                if s.text not in checked:
                    checked[s.text] = s.labels_and_getter(msg)
                entry = series[s.text] = [[], [(lab, g, []) for lab, g in checked[s.text]]]
            entry[0].append(t)
            for _, g, values in entry[1]:
                values.append(g(msg))
    for specs in axes:
        for s in specs:
            if s.channel not in channels:
                raise PlotError("channel %s is not in %s (channels: %s)" % (
                    s.channel, path, ", ".join(sorted(channels)) or "none"))
            if s.text not in series and s.text not in checked:
                if clock == "utime" and "ROBOT_STATE" not in channels:
                    raise PlotError("%s: the log has no ROBOT_STATE to give robot time; use --clock receive" % s.text)
                what = "in the window" if start is not None or end is not None else "decodable"
                raise PlotError("%s: no message of %s %s" % (s.text, s.channel, what))
    return series, reader


def plot(path, axes, out=None, clock="utime", start=None, end=None, title=None):
    series, reader = collect(path, axes, clock, start, end)
    import matplotlib
    show = out is None
    if show and not os.environ.get("DISPLAY"):
        raise PlotError("no display ($DISPLAY is not set): give --out FILE.png")
    if not show:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(len(axes), 1, sharex=True, squeeze=False, figsize=(10, 2.6 * len(axes) + 1))
    n_points = 0
    for ax, specs in zip(axs[:, 0], axes):
        for s in specs:
            times, lines = series.get(s.text, [[], []])
            for label, _, values in lines:
                ax.plot(times, values, label=label, linewidth=1)
                n_points += len(values)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    axs[-1, 0].set_xlabel("robot time (utime) [s]" if clock == "utime" else "receive time since the first event [s]")
    fig.suptitle(title or os.path.basename(path))
    fig.tight_layout()
    if show:
        plt.show()
    else:
        fig.savefig(out, dpi=100)
    plt.close(fig)
    return n_points, reader


def stats(path, specs, clock="utime", start=None, end=None):
    """[(label, n, mean, rms, std, min, max)] of each series in the window (NaNs left out), and the reader.

    std is about the mean (population): the noise of a series that rests on an offset."""
    series, reader = collect(path, [specs], clock, start, end)
    rows = []
    for s in specs:
        for label, _, values in series.get(s.text, [[], []])[1]:
            x = [v for v in values if math.isfinite(v)]
            if not x:
                rows.append((label, 0, math.nan, math.nan, math.nan, math.nan, math.nan))
                continue
            mean = sum(x) / len(x)
            rows.append((label, len(x), mean, math.sqrt(sum(v * v for v in x) / len(x)),
                         math.sqrt(sum((v - mean) ** 2 for v in x) / len(x)), min(x), max(x)))
    return rows, reader


def add_stats_arguments(p):
    p.add_argument("file", help="LCM log file")
    p.add_argument("fields", nargs="+", metavar="CHANNEL.field[i]", help="the series to summarize")
    p.add_argument("--start", type=float, metavar="S", help="window start [s] on the chosen clock")
    p.add_argument("--end", type=float, metavar="S", help="window end [s] on the chosen clock")
    p.add_argument("--clock", choices=("utime", "receive"), default="utime",
                   help="utime: the robot clock (default); receive: the log's receive timestamps")


def check_window(args):
    if args.start is not None and args.end is not None and args.end <= args.start:
        raise PlotError("--end (%g) must be after --start (%g)" % (args.end, args.start))
    for v, name in ((args.start, "--start"), (args.end, "--end")):
        if v is not None and not math.isfinite(v):
            raise PlotError("%s must be a finite number" % name)


def run_stats(args):
    """`qm log stats` (args from add_stats_arguments); returns the exit code."""
    try:
        check_window(args)
        specs = [Spec(t) for g in args.fields for t in g.split(",") if t.strip()]
        rows, reader = stats(args.file, specs, args.clock, args.start, args.end)
    except PlotError as e:
        print("qm log stats: error: %s" % e, file=sys.stderr)
        return 2
    w = max(len(r[0]) for r in rows)
    print("%-*s %7s %12s %12s %12s %12s %12s" % (w, "series", "n", "mean", "rms", "std", "min", "max"))
    for label, n, mean, rms, std, lo, hi in rows:
        print("%-*s %7d %12.6g %12.6g %12.6g %12.6g %12.6g" % (w, label, n, mean, rms, std, lo, hi))
    if reader.warning:
        print("WARNING: %s (read up to there)" % reader.warning, file=sys.stderr)
    return 0


def add_arguments(p):
    p.add_argument("file", help="LCM log file")
    p.add_argument("fields", nargs="+", metavar="CHANNEL.field[i]",
                   help="one axis per argument; comma-joined specs share an axis")
    p.add_argument("--out", metavar="FILE.png", help="write the plot here (default: a window, if there is a display)")
    p.add_argument("--start", type=float, metavar="S", help="window start [s] on the chosen clock")
    p.add_argument("--end", type=float, metavar="S", help="window end [s] on the chosen clock")
    p.add_argument("--clock", choices=("utime", "receive"), default="utime",
                   help="utime: the robot clock (default); receive: the log's receive timestamps")
    p.add_argument("--title", help="figure title (default: the log's file name)")


def run(args):
    """`qm log plot` (args from add_arguments); returns the exit code."""
    try:
        check_window(args)
        axes = parse_axes(args.fields)
        if not any(axes):
            raise PlotError("no field given")
        n, reader = plot(args.file, axes, args.out, args.clock, args.start, args.end, args.title)
    except PlotError as e:
        print("qm log plot: error: %s" % e, file=sys.stderr)
        return 2
    if args.out:
        print("wrote %s (%d points)" % (args.out, n))
    if reader.warning:
        print("WARNING: %s (plotted up to there)" % reader.warning, file=sys.stderr)
    return 0
