"""Runs the real stack under the real supervisor (qm_supervisor, real processes, real LCM UDP
multicast) and reads what it recorded. Used by the integration tests (tests/*/) and the
experiment runner.

Each run gets its own LCM port, so that runs side by side never hear each other.
The build is $QM_BUILD_DIR (read at import; tools given --build-dir call
qmtools.paths.use_build_dir() before importing this module).
"""

import math
import os
import signal
import subprocess
import time
import tomllib
from pathlib import Path

from qmtools import toml_write
from qmtools.lcmlog import Decoder, LogReader
from qmtools.paths import SOURCE_DIR, build_dir

BUILD_DIR = build_dir()
SUPERVISOR = BUILD_DIR / "bin" / "qm_supervisor"
LAUNCH_DIR = SOURCE_DIR / "config" / "launch"

# Bounds on waiting, generous because the machines are shared; they never assert speed.
RUN_TIMEOUT_S = 300


def lcm_url(port):
    return "udpm://239.255.76.67:%d?ttl=0" % port


def wait_for(predicate, timeout, what, poll=0.05):
    """Polls predicate() until it returns something true and returns that; fails naming `what`
    after timeout seconds (a bounded wait, never a bare sleep)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(poll)
    raise AssertionError("timed out after %.0f s waiting for %s" % (timeout, what))


def write_launch(launch, path):
    """Writes a parsed launch file (dict with 'run' and 'process') back as TOML."""
    return toml_write.write({"run": dict(launch.get("run", {})), "process": list(launch["process"])}, path)


def derive_launch(name, tmp_path, extra_args=None):
    """The shipped launch file config/launch/<name>.toml with extra arguments per process
    (e.g. {"hal": ["--duration", "5"]}), written into tmp_path."""
    launch = tomllib.loads((LAUNCH_DIR / (name + ".toml")).read_text())
    for p in launch["process"]:
        p["args"] = list(p.get("args", [])) + list((extra_args or {}).get(p["name"], []))
    return write_launch(launch, Path(tmp_path) / (name + ".toml"))


class Run:
    """One supervised run: the supervisor's exit code, output, and the recorded log."""

    def __init__(self, launch_path, log_path, port, supervisor_args=()):
        self.log_path = Path(log_path)
        self.proc = subprocess.Popen(
            [str(SUPERVISOR), str(launch_path), "--log", str(log_path), "--lcm-url", lcm_url(port),
             *supervisor_args],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.returncode = None
        self.stdout = self.stderr = ""

    def wait(self, timeout=RUN_TIMEOUT_S):
        try:
            self.stdout, self.stderr = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.stdout, self.stderr = self.proc.communicate()
            raise AssertionError("supervisor did not finish within %d s:\n%s" % (timeout, self.stderr[-4000:]))
        self.returncode = self.proc.returncode
        return self


def run_stack(name, tmp_path, port, sim_duration, extra_args=None, supervisor_args=()):
    extra = {k: list(v) for k, v in (extra_args or {}).items()}
    extra.setdefault("hal", []).extend(["--duration", str(sim_duration)])
    launch = derive_launch(name, tmp_path, extra)
    return Run(launch, Path(tmp_path) / (name + ".lcmlog"), port, supervisor_args).wait()


# LCM's own loopback self-test message on opening a udpm URL; not part of the stack's traffic.
LCM_INTERNAL_CHANNELS = {"LCM_SELF_TEST"}


class Log:
    """The decoded messages of a log, by channel, in receive order (LCM's internal channels
    left out); `reader.warning` says whether the log was truncated or corrupt."""

    def __init__(self, path):
        self.reader = LogReader(path)
        self.decoder = Decoder()
        self.raw = {}
        self.messages = {}
        for ev in self.reader:
            if ev.channel in LCM_INTERNAL_CHANNELS:
                continue
            self.raw.setdefault(ev.channel, []).append(ev.data)
            self.messages.setdefault(ev.channel, []).append(self.decoder.decode(ev.data))

    def channel(self, name):
        return self.messages.get(name, [])

    def heartbeats(self, process):
        return [h for h in self.channel("HEARTBEAT") if h.process == process]


def non_finite_fields(msg, prefix=""):
    """Names of float fields of an LCM message (nested arrays included) that are NaN or inf."""
    bad = []

    def visit(v, name):
        if isinstance(v, float):
            if not math.isfinite(v):
                bad.append(name)
        elif isinstance(v, (list, tuple)):
            for i, x in enumerate(v):
                visit(x, "%s[%d]" % (name, i))
        elif hasattr(v, "__slots__"):
            for s in v.__slots__:
                visit(getattr(v, s), name + "." + s)

    visit(msg, prefix or type(msg).__name__)
    return bad


def latest_heartbeat(log_path, process):
    """The newest heartbeat of `process` in a log that may still be growing (or None)."""
    if not Path(log_path).exists():
        return None
    dec = Decoder()
    found = None
    for ev in LogReader(log_path):
        if ev.channel == "HEARTBEAT":
            h = dec.decode(ev.data)
            if h is not None and h.process == process:
                found = h
    return found


def kill(pid, sig=signal.SIGKILL):
    os.kill(pid, sig)
