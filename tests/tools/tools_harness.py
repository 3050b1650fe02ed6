"""Shared by the tests of the log inspection and replay tools (tests/tools/): synthetic logs
written with the generated qm types, the tools run as `./qm` runs them, bounded waits.

Ports: one range per test file, so that runs side by side never hear each other: 7950-7989 for
the tools' tests, and 7640-7649 for test_faults.py, which runs the stack (tests/tools/CMakeLists.txt)."""

import os
import subprocess
import sys
from pathlib import Path

from qmtools.lcmlog import write_event
from qmtools.paths import SOURCE_DIR, build_dir
from qmtools.stack import lcm_url, wait_for  # noqa: F401 - re-exported for the tests

BUILD_DIR = build_dir()
TIMEOUT_S = 120


def run_tool(module, *args, timeout=TIMEOUT_S, env=None, input=None):
    """python -m qmtools.<module> --build-dir <build> args..., as `./qm` runs it."""
    cmd = [sys.executable, "-m", "qmtools." + module, "--build-dir", str(BUILD_DIR), *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env, input=input)


def robot_state(seq, utime):
    import qm
    m = qm.robot_state_t()
    m.seq, m.utime = seq, utime
    m.q = [0.01 * seq + i for i in range(18)]
    return m


def joint_cmd(seq, utime):
    import qm
    m = qm.joint_command_t()
    m.seq, m.utime = seq, utime
    m.tau_ff = [float(seq % 7) - i for i in range(18)]
    m.source = "wbc"
    return m


def heartbeat(process, ticks, utime):
    import qm
    h = qm.heartbeat_t()
    h.utime, h.process, h.pid, h.state, h.status, h.ticks = utime, process, 1234, 1, "ok", ticks
    return h


class LogBuilder:
    """Writes events in order; times in microseconds."""

    def __init__(self, path):
        self.path = Path(path)
        self.f = open(self.path, "wb")
        self.n = 0
        self.offsets = []  # file offset of each event's start

    def add(self, t_us, channel, msg_or_bytes):
        data = msg_or_bytes if isinstance(msg_or_bytes, (bytes, bytearray)) else msg_or_bytes.encode()
        self.offsets.append(self.f.tell())
        write_event(self.f, self.n, t_us, channel, bytes(data))
        self.n += 1

    def close(self):
        self.f.close()
        return self.path


def stack_like_log(path, ticks=1000, t0=1_700_000_000_000_000, missing=(500,), cmd_delay_us=300):
    """ROBOT_STATE at 1 kHz (robot utime from 0), JOINT_CMD cmd_delay_us after each, HEARTBEAT of
    'hal' every 100 ticks; the seqs in `missing` are left out (a gap)."""
    b = LogBuilder(path)
    for k in range(ticks):
        t = t0 + k * 1000
        if k % 100 == 0:
            b.add(t, "HEARTBEAT", heartbeat("hal", k, t))
        if k in missing:
            continue
        b.add(t, "ROBOT_STATE", robot_state(k, k * 1000))
        b.add(t + cmd_delay_us, "JOINT_CMD", joint_cmd(k, k * 1000))
    return b
