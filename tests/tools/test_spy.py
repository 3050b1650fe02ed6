"""qm spy (python/qmtools/spy.py) over logs with known content, a truncated log, a live bus with a
known publisher, and its errors."""

import json
import subprocess
import sys
import time

import pytest

from tools_harness import BUILD_DIR, LogBuilder, heartbeat, lcm_url, robot_state, run_tool, stack_like_log

PORT = 7950  # 7950-7954


def spy_json(*args):
    r = run_tool("spy", "--once", "--json", *args)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def by_channel(out):
    return {c["channel"]: c for c in out["channels"]}


def test_log_table_counts_rates_gaps_latency_heartbeats(tmp_path):
    b = stack_like_log(tmp_path / "run.lcmlog", ticks=1000, missing=(500,), cmd_delay_us=300)
    # A message of no known type, and a robot_state_t cut short (a decode error).
    b.add(1_700_000_001_000_000, "RAW", b"\x01" * 40)
    b.add(1_700_000_001_000_100, "BROKEN", robot_state(0, 0).encode()[:100])
    b.close()
    out = spy_json("--log", b.path)
    ch = by_channel(out)
    assert set(ch) == {"ROBOT_STATE", "JOINT_CMD", "HEARTBEAT", "RAW", "BROKEN"}
    rs, jc = ch["ROBOT_STATE"], ch["JOINT_CMD"]
    assert rs["type"] == "robot_state_t" and jc["type"] == "joint_command_t"
    assert rs["count"] == 999 and jc["count"] == 999
    assert rs["seq_gaps"] == 1 and jc["seq_gaps"] == 1 and rs["seq_repeats"] == 0
    assert rs["seq_first"] == 0 and rs["seq_last"] == 999
    assert rs["rate_hz"] == pytest.approx(998 / 0.999, rel=1e-6)
    assert rs["interval_max_ms"] == pytest.approx(2.0)
    assert rs["interval_p99_ms"] == pytest.approx(1.0)
    assert rs["rate_1s_hz"] == pytest.approx(999, abs=1)
    assert jc["latency_p50_ms"] == pytest.approx(0.3) and jc["latency_max_ms"] == pytest.approx(0.3)
    assert jc["latency_samples"] == 999
    assert ch["RAW"]["type"] == "?" and ch["RAW"]["unknown_type"] == 1
    assert ch["BROKEN"]["type"] == "robot_state_t" and ch["BROKEN"]["decode_errors"] == 1
    hb = {h["process"]: h for h in out["heartbeats"]}
    assert hb["hal"]["state"] == "RUNNING" and hb["hal"]["ticks"] == 900
    assert hb["hal"]["tick_rate_hz"] == pytest.approx(1000.0)
    assert out["log_warning"] is None


def test_text_table(tmp_path):
    b = stack_like_log(tmp_path / "run.lcmlog", ticks=200)
    b.close()
    r = run_tool("spy", "--once", "--log", b.path)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert any(l.startswith("ROBOT_STATE") and "robot_state_t" in l for l in lines), r.stdout
    assert any(l.startswith("hal") and "RUNNING" in l for l in lines), r.stdout


def test_truncated_log_is_read_up_to_the_damage_with_its_offset(tmp_path):
    b = stack_like_log(tmp_path / "run.lcmlog", ticks=100, missing=())
    b.close()
    data = b.path.read_bytes()
    last = b.offsets[-1]
    cut = tmp_path / "cut.lcmlog"
    cut.write_bytes(data[:last + 30])  # inside the last event (a JOINT_CMD)
    out = spy_json("--log", cut)
    ch = by_channel(out)
    assert ch["ROBOT_STATE"]["count"] == 100 and ch["JOINT_CMD"]["count"] == 99
    assert "truncated" in out["log_warning"] and ("byte %d" % last) in out["log_warning"]
    r = run_tool("spy", "--once", "--log", cut)
    assert r.returncode == 0 and ("byte %d" % last) in r.stderr


def test_live_bus_counts_a_known_publisher(tmp_path):
    """A publisher of N robot_state_t at 1 kHz (its own process): spy counts every one, at its rate."""
    url = lcm_url(PORT)
    n = 1500
    pub = tmp_path / "pub.py"
    pub.write_text(
        "import sys, time, lcm, qm\n"
        "lc = lcm.LCM(sys.argv[1])\n"
        "t0 = time.monotonic()\n"
        "for k in range(%d):\n"
        "    while time.monotonic() < t0 + k * 1e-3: pass\n"
        "    m = qm.robot_state_t(); m.seq = k; m.utime = k * 1000; lc.publish('ROBOT_STATE', m.encode())\n" % n)
    spy = subprocess.Popen([sys.executable, "-m", "qmtools.spy", "--build-dir", str(BUILD_DIR), "--url", url,
                            "--once", "--json", "--duration", "10"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True)
    try:
        # Publish only once spy is subscribed (its first line says so).
        line = spy.stderr.readline()
        assert "listening on" in line, line
        p = subprocess.run([sys.executable, str(pub), url], capture_output=True, text=True, timeout=60)
        assert p.returncode == 0, p.stderr
        out, err = spy.communicate(timeout=60)
    finally:
        if spy.poll() is None:
            spy.kill()
            spy.wait()
    assert spy.returncode == 0, err
    res = json.loads(out)
    rs = by_channel(res)["ROBOT_STATE"]
    print("live: %d of %d, %.1f Hz, gaps %d, spy CPU %.1f %%" % (rs["count"], n, rs["rate_hz"], rs["seq_gaps"],
                                                                 100 * res["cpu_fraction"]))
    assert rs["count"] == n and rs["seq_gaps"] == 0 and rs["seq_first"] == 0 and rs["seq_last"] == n - 1
    assert rs["rate_hz"] == pytest.approx(1000, rel=0.05)
    assert 0 <= res["cpu_fraction"] < 1


@pytest.mark.parametrize("args, text", [
    (["--log", "/nonexistent/x.lcmlog", "--once"], "no such file: /nonexistent/x.lcmlog"),
    (["--json"], "--json needs --once"),
    (["--once", "--duration", "0"], "--duration must be > 0"),
    (["--url", "bogus://x", "--once"], "cannot open LCM at bogus://x"),
    (["--log", "x", "--gui"], "--gui shows a live bus"),
])
def test_errors_name_the_problem(args, text):
    r = run_tool("spy", *args)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert text in r.stderr and "Traceback" not in r.stderr


def test_interactive_view_needs_a_terminal(tmp_path):
    b = stack_like_log(tmp_path / "run.lcmlog", ticks=10)
    b.close()
    r = run_tool("spy", "--log", b.path, input="")
    assert r.returncode == 2 and "needs a terminal" in r.stderr


def test_curses_view_draws_and_navigates(tmp_path):
    """The interactive view in a pseudo-terminal: the table, a channel's last message, a field
    expanded, a filter, quit."""
    import os
    import pty
    import select as sel
    b = stack_like_log(tmp_path / "run.lcmlog", ticks=50)
    b.close()
    import fcntl
    import struct
    import termios
    pid, fd = pty.fork()
    if pid == 0:
        fcntl.ioctl(0, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 160, 0, 0))
        os.environ["TERM"] = "xterm"
        os.execv(sys.executable, [sys.executable, "-m", "qmtools.spy", "--build-dir", str(BUILD_DIR),
                                  "--log", str(b.path), "--refresh", "0.05"])
    screen = b""

    def read_until(token, timeout=30):
        nonlocal screen
        if token in screen:
            return True
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            r, _, _ = sel.select([fd], [], [], 0.1)
            if r:
                try:
                    chunk = os.read(fd, 65536)
                except OSError:
                    break
                screen += chunk
                if token in screen:
                    return True
        return False

    try:
        assert read_until(b"ROBOT_STATE"), screen[-2000:]
        assert read_until(b"RUNNING")
        # Down to ROBOT_STATE (rows: HEARTBEAT, JOINT_CMD, ROBOT_STATE), open it, expand q.
        os.write(fd, b"\x1bOB\x1bOB\r")
        assert read_until(b"robot_state_t, 50 messages"), screen[-2000:]
        screen = b""
        os.write(fd, b"\x1bOB\x1bOB\r")  # rows: seq, utime, q
        assert read_until(b"[17] = "), screen[-2000:]
        screen = b""
        os.write(fd, b"/imu_ang\r")  # the filter keeps one field
        assert read_until(b"imu_angular_velocity = "), screen[-2000:]
        os.write(fd, b"q")
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                break
            read_until(b"\x00", timeout=0.1)
        else:
            raise AssertionError("spy did not quit on 'q'")
        assert os.waitstatus_to_exitcode(status) == 0
    finally:
        try:
            os.kill(pid, 9)
            os.waitpid(pid, 0)
        except (ProcessLookupError, ChildProcessError):
            pass
        os.close(fd)


def test_live_bus_pump_handles_messages_and_returns_a_ready_key_promptly():
    """LiveBus.pump over in-process LCM: what is published is handled, a readable extra fd (the
    keyboard of the live view) ends the pump within its poll period, and without one the pump
    returns empty after its timeout."""
    import os
    from qmtools.lcmlog import Decoder
    from qmtools.spy import _KEY_POLL_S, LiveBus, Monitor
    m = Monitor(Decoder())
    bus = LiveBus("memq://", m)
    for k in range(3):
        bus.lc.publish("ROBOT_STATE", robot_state(k, k * 1000).encode())
    r, w = os.pipe()
    try:
        t0 = time.monotonic()
        assert bus.pump(0.1, extra_fds=[r]) == []
        assert time.monotonic() - t0 >= 0.1
        assert m.channels["ROBOT_STATE"].count == 3 and m.channels["ROBOT_STATE"].seq_last == 2
        # A key pressed while the pump waits ends it within about one poll period.
        import threading
        press = threading.Timer(0.2, os.write, (w, b"q"))
        t0 = time.monotonic()
        press.start()
        assert bus.pump(10.0, extra_fds=[r]) == [r]
        press.join()
        waited = time.monotonic() - t0
        assert 0.2 <= waited < 0.2 + 10 * _KEY_POLL_S, waited
    finally:
        os.close(r)
        os.close(w)


def test_ctrl_c_while_the_pump_waits_is_a_keyboard_interrupt(tmp_path):
    """LCM's wait returns an error when a signal interrupts it; Ctrl-C must still end spy as an
    interrupt (exit code 130 in main), not as a traceback."""
    script = tmp_path / "sigint.py"
    script.write_text(
        "import os, signal, threading\n"
        "from qmtools.paths import use_build_dir\n"
        "use_build_dir(%r)\n"
        "from qmtools.lcmlog import Decoder\n"
        "from qmtools.spy import LiveBus, Monitor\n"
        "bus = LiveBus('memq://', Monitor(Decoder()))\n"
        "threading.Timer(0.2, os.kill, (os.getpid(), signal.SIGINT)).start()\n"
        "try:\n"
        "    bus.pump(30.0)\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted')\n" % str(BUILD_DIR))
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == "interrupted", r.stdout + r.stderr
