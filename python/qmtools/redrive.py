#!/usr/bin/env python3
"""qm redrive: "did my change alter the controller?" Feeds a recorded run's inputs to one process
(qm_wbc by default; qm_admittance, qm_estimator) in lockstep and compares what it publishes with
what the log recorded, bit for bit, naming the first tick and field that differ.

    ./qm redrive results/ee_push/ours/run.lcmlog                 # wbc, with the run's launch.toml
    ./qm redrive run.lcmlog --launch my_launch.toml --process admittance
    ./qm redrive run.lcmlog --config-overlay changed.toml        # a changed config/wbc.toml key
    ./qm redrive run.lcmlog --overlay admittance=gains.toml     # changed tracking gains

The process is the node class of the real process, built into qm_redrive (tools/redrive/), fed in
one thread over an in-process bus: the log's input events in log order, payloads untouched, each
followed by everything the node publishes in answer. Its flags are those the launch file gave the
process (--launch; default: launch.toml next to the log, as `qm experiment` writes it), plus
--config-overlay files after its last --config, plus --arg extras.

Outputs compared per channel, matched by seq: wbc JOINT_CMD and WBC_DEBUG (without solve_time_us,
a wall-clock time), admittance PROXY, estimator BASE_STATE. Exit code 0 when every compared
message is bit-identical, 1 when one differs (the first is named) or a seq is missing, 2 on
bad input.
"""

import argparse
import math
import os
import re
import struct
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

from qmtools.paths import SOURCE_DIR, build_dir, use_build_dir

PROCESSES = {
    # name: (executable in launch files, outputs compared)
    "wbc": ("qm_wbc", ["JOINT_CMD", "WBC_DEBUG"]),
    "admittance": ("qm_admittance", ["PROXY"]),
    "estimator": ("qm_estimator", ["BASE_STATE"]),
}
# Fields that hold wall-clock measurements, not results: not compared.
VOLATILE_FIELDS = {"wbc_debug_t": {"solve_time_us"}}
_SEQ = struct.Struct(">q")


class RedriveError(Exception):
    pass


def expand(text, launch_dir, build):
    def sub(m):
        name = m.group(1)
        values = {"QM_SOURCE_DIR": os.environ.get("QM_SOURCE_DIR", str(SOURCE_DIR)),
                  "QM_BUILD_DIR": str(build), "LAUNCH_DIR": str(launch_dir)}
        if name not in values:
            raise RedriveError("unknown variable ${%s} in %r" % (name, text))
        return values[name]
    return re.sub(r"\$\{([^}]*)\}", sub, text)


def process_args(launch_path, process, build):
    """The args the launch file gives `process` (matched by name, else by executable), expanded."""
    try:
        launch = tomllib.loads(Path(launch_path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise RedriveError("cannot read launch file %s: %s" % (launch_path, e))
    exe = PROCESSES[process][0]
    procs = launch.get("process", [])
    found = [p for p in procs if p.get("name") == process] or [p for p in procs if p.get("exec") == exe]
    launch_dir = Path(launch_path).resolve().parent
    if not found:
        composed = [p for p in procs if p.get("exec") == "qm_controller"]
        if composed:  # the experiments' layout: the node's own flags out of qm_controller's
            p = composed[0]
            return p.get("name", process), composed_args([expand(a, launch_dir, build) for a in p.get("args", [])],
                                                         process)
        raise RedriveError("launch file %s has no process '%s' (%s) (processes: %s)" % (
            launch_path, process, exe, ", ".join(p.get("name", "?") for p in procs)))
    p = found[0]
    return p.get("name", process), [expand(a, launch_dir, build) for a in p.get("args", [])]


# Flags a node takes under its own name in qm_controller (controller/src/controller_main.cpp);
# the renamed ones (--wbc-config, ...) are runner.COMPOSED_FLAGS, read backwards.
NODE_FLAGS_KEPT = {"wbc": ("--model", "--mode"), "admittance": ("--model",), "estimator": ("--truth",)}
FLAGS_WITHOUT_VALUE = {"--truth"}


def composed_args(args, process):
    """The flags `process`'s node takes, from the args of a qm_controller: [--flag value]...; the
    others (its standard flags, --telemetry-url, another node's config) are not the node's."""
    from qmtools.experiments.runner import COMPOSED_FLAGS
    table = {composed: own for (proc, own), composed in COMPOSED_FLAGS.items() if proc == process}
    table.update({f: f for f in NODE_FLAGS_KEPT[process]})
    out, i = [], 0
    while i < len(args):
        flag, value = args[i], None
        if "=" in flag:
            flag, value = flag.split("=", 1)
        elif flag not in FLAGS_WITHOUT_VALUE and i + 1 < len(args):
            value, i = args[i + 1], i + 1
        i += 1
        if flag in table:
            out += [table[flag]] + ([value] if value is not None and flag not in FLAGS_WITHOUT_VALUE else [])
    return out


def add_overlays(args, overlays):
    """overlays: [(flag, file)]; each file right after the last file given with its flag (the
    layer that overrides it), or at the end when the flag is not there."""
    args = list(args)
    for flag, path in overlays:
        extra = [flag, str(Path(path).resolve())]
        last = max((i for i, a in enumerate(args) if a == flag), default=None)
        if last is None:
            args += extra
        else:
            args[last + 2:last + 2] = extra
    return args


def _field_diff(a, b, path=""):
    """The first field where two decoded messages differ bit for bit: (path, a value, b value)."""
    if isinstance(a, float) and isinstance(b, float):
        if struct.pack(">d", a) != struct.pack(">d", b):
            return path, a, b
        return None
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        if len(a) != len(b):
            return path + " (length)", len(a), len(b)
        for i, (x, y) in enumerate(zip(a, b)):
            d = _field_diff(x, y, "%s[%d]" % (path, i))
            if d:
                return d
        return None
    if hasattr(a, "__slots__") and hasattr(b, "__slots__"):
        skip = VOLATILE_FIELDS.get(type(a).__name__, set())
        for s in a.__slots__:
            if s in skip:
                continue
            d = _field_diff(getattr(a, s), getattr(b, s), (path + "." if path else "") + s)
            if d:
                return d
        return None
    if a != b:
        return path, a, b
    return None


def by_seq(path, channels):
    """{channel: {seq: payload}} of a log (the first message of each seq), and the reader."""
    from qmtools.lcmlog import LogReader
    reader = LogReader(path)
    out = {c: {} for c in channels}
    for ev in reader:
        d = out.get(ev.channel)
        if d is not None and len(ev.data) >= 16:
            seq = _SEQ.unpack_from(ev.data, 8)[0]
            d.setdefault(seq, ev.data)
    return out, reader


def compare(logged, redriven, decoder):
    """Per channel: {channel, compared, identical, first_diff, missing, extra}."""
    results = []
    for ch in logged:
        a, b = logged[ch], redriven.get(ch, {})
        common = sorted(set(a) & set(b))
        res = {"channel": ch, "logged": len(a), "redriven": len(b), "compared": len(common), "differing": 0,
               "first_diff": None, "missing": sorted(set(a) - set(b))[:10], "n_missing": len(set(a) - set(b)),
               "n_extra": len(set(b) - set(a))}
        for seq in common:
            x, y = a[seq], b[seq]
            if x == y:
                continue
            mx, my = decoder.decode(x), decoder.decode(y)
            if mx is None or my is None:
                diff = ("<payload>", "%d bytes" % len(x), "%d bytes" % len(y))
            else:
                diff = _field_diff(mx, my)
            if diff is None:
                continue  # only volatile fields differ
            res["differing"] += 1
            if res["first_diff"] is None:
                utime = getattr(mx, "utime", None) if mx is not None else None
                res["first_diff"] = {"seq": seq, "utime_s": utime / 1e6 if utime is not None else None,
                                     "field": diff[0], "logged": diff[1], "redriven": diff[2]}
        results.append(res)
    return results


def _fmt(v):
    if isinstance(v, float):
        return "%.17g" % v if math.isfinite(v) else str(v)
    return repr(v)


def main(argv=None):
    p = argparse.ArgumentParser(prog="qm redrive", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", help="LCM log of a recorded run")
    p.add_argument("--build-dir", default=str(build_dir()), help="build with bin/qm_redrive and the generated types")
    p.add_argument("--process", choices=sorted(PROCESSES), default="wbc", help="the process re-driven (default wbc)")
    p.add_argument("--launch", help="the run's launch file (default: launch.toml next to the log)")
    p.add_argument("--config-overlay", action="append", default=[], metavar="TOML",
                   help="an extra config layer after the process's last --config (repeatable)")
    p.add_argument("--overlay", action="append", default=[], metavar="FLAG=TOML",
                   help="an extra layer after the last file the process gets with --FLAG, e.g. "
                        "--overlay admittance=gains.toml (repeatable)")
    p.add_argument("--arg", action="append", default=[], metavar="ARG",
                   help="an extra argument for the process (repeatable, e.g. --arg=--mode --arg=ci)")
    p.add_argument("--explain", action="append", type=int, default=[], metavar="SEQ",
                   help="wbc: print, for the tick of this seq (repeatable), what each equality row of each level "
                        "asked and what the solution gave it, and each task's active inequalities")
    p.add_argument("--keep", metavar="FILE", help="keep the re-driven outputs as an LCM log here")
    p.add_argument("--json", action="store_true", help="print the comparison as JSON")
    args = p.parse_args(argv)
    try:
        return _run(args)
    except RedriveError as e:
        print("qm redrive: error: %s" % e, file=sys.stderr)
        return 2


def _run(args):
    build = use_build_dir(args.build_dir)
    log = Path(args.file)
    if not log.is_file():
        raise RedriveError("no such file: %s" % log)
    launch = Path(args.launch) if args.launch else log.parent / "launch.toml"
    if not launch.is_file():
        raise RedriveError("no launch file %s: give the run's launch file with --launch" % launch)
    overlays = [("--config", o) for o in args.config_overlay]
    for x in args.overlay:
        flag, sep, path = x.partition("=")
        if not sep or not flag.strip("-") or not path:
            raise RedriveError("bad --overlay %r: expected FLAG=TOML, e.g. admittance=gains.toml" % x)
        overlays.append(("--" + flag.lstrip("-"), path))
    for flag, o in overlays:
        if not Path(o).is_file():
            raise RedriveError("no such config overlay: %s" % o)
    exe = build / "bin" / "qm_redrive"
    if not exe.is_file():
        raise RedriveError("%s is not built (cmake --build %s --target qm_redrive)" % (exe, build))
    name, pargs = process_args(launch, args.process, build)
    pargs = add_overlays(pargs, overlays) + list(args.arg)
    if args.explain and args.process != "wbc":
        raise RedriveError("--explain is for --process wbc (the hierarchy's rows)")
    for seq in args.explain:
        pargs += ["--explain", str(seq)]
    if "--name" not in pargs:
        pargs += ["--name", name]  # JOINT_CMD.source and heartbeats carry the launch name
    outputs = PROCESSES[args.process][1]
    from qmtools.lcmlog import Decoder
    decoder = Decoder()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.keep) if args.keep else Path(tmp) / "redriven.lcmlog"
        cmd = [str(exe), "--log", str(log), "--out", str(out), args.process, *pargs]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise RedriveError("qm_redrive failed (%d): %s" % (r.returncode, (r.stderr or r.stdout).strip()[-2000:]))
        if args.explain:  # the rows, as qm_redrive printed them
            print("\n".join(l for l in r.stdout.splitlines() if not re.match(r"qm_redrive: \S+: fed \d+ input events", l)))
            if r.stderr.strip():
                print(r.stderr.strip(), file=sys.stderr)
        logged, reader = by_seq(log, outputs)
        redriven, _ = by_seq(out, outputs)
    results = compare(logged, redriven, decoder)
    identical = all(x["differing"] == 0 and x["n_missing"] == 0 and x["compared"] > 0 for x in results)
    if args.json:
        import json
        print(json.dumps({"process": args.process, "args": pargs, "identical": identical, "channels": results,
                          "log_warning": reader.warning}, indent=1, default=str))
    else:
        print("re-drove %s (%s) on %s" % (name, PROCESSES[args.process][0], log))
        for x in results:
            line = "  %-10s %d of %d logged seqs re-driven, %d compared: " % (
                x["channel"], x["compared"], x["logged"], x["compared"])
            if x["compared"] == 0:
                line += "NOTHING TO COMPARE"
            elif x["differing"] == 0:
                line += "all bit-identical" + (" (apart from %s)" % ", ".join(sorted(
                    f for fs in VOLATILE_FIELDS.values() for f in fs)) if x["channel"] == "WBC_DEBUG" else "")
            else:
                d = x["first_diff"]
                line += "%d differ; first at seq %d (utime %s s), field %s: logged %s, re-driven %s" % (
                    x["differing"], d["seq"], "%.3f" % d["utime_s"] if d["utime_s"] is not None else "?",
                    d["field"], _fmt(d["logged"]), _fmt(d["redriven"]))
            if x["n_missing"]:
                line += "; %d logged seqs not re-driven (first: %s)" % (x["n_missing"], x["missing"][:3])
            print(line)
        print("IDENTICAL" if identical else "DIFFERENT")
    if reader.warning:
        print("WARNING: %s (compared up to there)" % reader.warning, file=sys.stderr)
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
