"""Helpers for the qm_supervisor integration tests: launch files, a running supervisor with its
output captured line by line, bounded waits."""

import itertools
import json
import os
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

from qmtools.stack import wait_for  # noqa: F401 (re-exported for the tests)

BUILD_DIR = Path(os.environ.get("QM_BUILD_DIR", Path(__file__).resolve().parents[2] / "build"))
SUPERVISOR = BUILD_DIR / "bin" / "qm_supervisor"
FIXTURE = BUILD_DIR / "bin" / "qm_test_heartbeat_process"

# Generous: the machine is shared and noisy. These bound waits; they never assert speed.
TIMEOUT_S = 60.0


def toml_str(s):
    return json.dumps(str(s))  # a JSON string of printable text is a valid TOML basic string


def write_launch(path, processes, url, heartbeat_timeout_ms=2000, startup_timeout_ms=20000,
                 ordered_start=None):
    """processes: list of dicts with name, exec, args, and optional heartbeat / on_exit."""
    lines = ["[run]", 'description = "test"', "lcm_url = %s" % toml_str(url),
             "heartbeat_timeout_ms = %d" % heartbeat_timeout_ms,
             "startup_timeout_ms = %d" % startup_timeout_ms]
    if ordered_start is not None:
        lines.append("ordered_start = %s" % ("true" if ordered_start else "false"))
    lines.append("")
    for p in processes:
        lines.append("[[process]]")
        lines.append("name = %s" % toml_str(p["name"]))
        lines.append("exec = %s" % toml_str(p.get("exec", FIXTURE)))
        args = p.get("args", ["--name", p["name"]])
        lines.append("args = [%s]" % ", ".join(toml_str(a) for a in args))
        if "heartbeat" in p:
            lines.append("heartbeat = %s" % ("true" if p["heartbeat"] else "false"))
        if "on_exit" in p:
            lines.append("on_exit = %s" % toml_str(p["on_exit"]))
        lines.append("")
    Path(path).write_text("\n".join(lines))
    return Path(path)


def fixture(name, *extra):
    return {"name": name, "args": ["--name", name, *map(str, extra)]}


class SupervisorRun:
    """A running qm_supervisor; stdout and stderr are collected line by line in threads."""

    def __init__(self, launch, *args, cwd=None):
        self.cond = threading.Condition()
        self.out, self.err = [], []
        self.proc = subprocess.Popen([str(SUPERVISOR), str(launch), *map(str, args)],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=cwd)
        self._threads = [threading.Thread(target=self._read, args=(self.proc.stdout, self.out), daemon=True),
                         threading.Thread(target=self._read, args=(self.proc.stderr, self.err), daemon=True)]
        for t in self._threads:
            t.start()

    def _read(self, stream, sink):
        for raw in stream:
            with self.cond:
                sink.append(raw.decode("utf-8", errors="replace").rstrip("\n"))
                self.cond.notify_all()
        with self.cond:
            self.cond.notify_all()

    def wait_line(self, pattern, stream="err", timeout=TIMEOUT_S):
        """The first match of regex `pattern` in a line of stdout/stderr; fails after timeout."""
        rx = re.compile(pattern)
        lines = self.err if stream == "err" else self.out
        deadline = time.monotonic() + timeout
        with self.cond:
            while True:
                for line in lines:
                    m = rx.search(line)
                    if m:
                        return m
                left = deadline - time.monotonic()
                if left <= 0 or (self.proc.poll() is not None and not any(t.is_alive() for t in self._threads)):
                    raise AssertionError("no line matching %r within %.0f s; stderr:\n%s\nstdout:\n%s"
                                         % (pattern, timeout, "\n".join(self.err), "\n".join(self.out)))
                self.cond.wait(min(left, 0.2))

    def pid_of(self, name):
        return int(self.wait_line(r"started '%s' \(pid (\d+)\)" % re.escape(name)).group(1))

    def wait_up(self, *names):
        for n in names:
            self.wait_line(r"'%s' is up" % re.escape(n))

    def wait(self, timeout=TIMEOUT_S):
        try:
            rc = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise AssertionError("qm_supervisor did not end within %.0f s; stderr:\n%s" % (timeout, "\n".join(self.err)))
        for t in self._threads:
            t.join(10)
        return rc

    def signal(self, sig):
        self.proc.send_signal(sig)

    def stderr_text(self):
        with self.cond:
            return "\n".join(self.err)

    def last_err_line(self):
        with self.cond:
            return self.err[-1] if self.err else ""

    def kill_if_running(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def pid_running(pid):
    """True if pid exists and is not a zombie."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        state = Path("/proc/%d/stat" % pid).read_text().rsplit(")", 1)[1].split()[0]
        return state != "Z"
    except (OSError, IndexError):
        return False


def wait_gone(pid, timeout=TIMEOUT_S):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not pid_running(pid):
            return True
        time.sleep(0.02)
    return False


_ports = itertools.count(0)


def next_url(base_port):
    """A distinct LCM URL per call, so tests never hear each other."""
    return "udpm://239.255.76.67:%d?ttl=0" % (base_port + next(_ports))
