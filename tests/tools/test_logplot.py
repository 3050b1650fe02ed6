"""qm log plot (python/qmtools/logplot.py): field specs, the robot clock, the window, a PNG, a
truncated log, and errors that name the problem."""

import statistics

import pytest

from qmtools import logplot
from qmtools.paths import use_build_dir
from tools_harness import BUILD_DIR, LogBuilder, heartbeat, run_tool, stack_like_log

use_build_dir(BUILD_DIR)


@pytest.fixture
def log(tmp_path):
    return stack_like_log(tmp_path / "run.lcmlog", ticks=300, missing=()).close()


def test_series_on_the_robot_clock(log):
    axes = logplot.parse_axes(["ROBOT_STATE.q[2],JOINT_CMD.tau_ff[0:2]", "HEARTBEAT.ticks"])
    series, reader = logplot.collect(log, axes, "utime", start=0.1, end=0.2)
    t, lines = series["ROBOT_STATE.q[2]"]
    assert t[0] == pytest.approx(0.1) and t[-1] == pytest.approx(0.2) and len(t) == 101
    assert lines[0][0] == "ROBOT_STATE.q[2]" and lines[0][2][0] == pytest.approx(0.01 * 100 + 2)
    assert [lab for lab, _, _ in series["JOINT_CMD.tau_ff[0:2]"][1]] == ["JOINT_CMD.tau_ff[0]", "JOINT_CMD.tau_ff[1]"]
    # HEARTBEAT has no seq: it is placed at its receive time through the last ROBOT_STATE.
    ht, hl = series["HEARTBEAT.ticks"]
    assert ht == pytest.approx([0.1, 0.2]) and hl[0][2] == [100.0, 200.0]
    assert reader.warning is None


def test_png_and_receive_clock(log, tmp_path):
    out = tmp_path / "x.png"
    r = run_tool("qmlog", "plot", log, "ROBOT_STATE.q[0]", "JOINT_CMD.tau_ff", "--out", out, "--clock", "receive")
    assert r.returncode == 0, r.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and "wrote" in r.stdout


def test_truncated_log_is_plotted_up_to_the_damage(log, tmp_path):
    data = log.read_bytes()
    cut = tmp_path / "cut.lcmlog"
    cut.write_bytes(data[:-7])
    out = tmp_path / "cut.png"
    r = run_tool("qmlog", "plot", cut, "ROBOT_STATE.q[0]", "--out", out)
    assert r.returncode == 0, r.stderr
    assert out.exists() and "truncated" in r.stderr and "at byte" in r.stderr


@pytest.mark.parametrize("spec, text", [
    ("NOPE.q", "channel NOPE is not in"),
    ("ROBOT_STATE.nope", "has no field 'nope'"),
    ("ROBOT_STATE.q[18]", "index 18 out of range"),
    ("ROBOT_STATE.q[a]", "bad index [a]"),
    ("ROBOT_STATE", "bad field spec"),
    ("JOINT_CMD.source", "is not a number"),
])
def test_bad_specs_are_named(log, tmp_path, spec, text):
    r = run_tool("qmlog", "plot", log, spec, "--out", tmp_path / "x.png")
    assert r.returncode == 2 and text in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_no_display_and_bad_window(log, tmp_path):
    import os
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    r = run_tool("qmlog", "plot", log, "ROBOT_STATE.q[0]", env=env)
    assert r.returncode == 2 and "no display" in r.stderr
    r = run_tool("qmlog", "plot", log, "ROBOT_STATE.q[0]", "--out", tmp_path / "x.png", "--start", "2", "--end", "1")
    assert r.returncode == 2 and "must be after --start" in r.stderr
    r = run_tool("qmlog", "plot", log, "ROBOT_STATE.q[0]", "--out", tmp_path / "x.png", "--start", "50")
    assert r.returncode == 2 and "no message of ROBOT_STATE in the window" in r.stderr


def test_stats_summarize_the_same_series_over_the_window(log):
    # stack_like_log: ROBOT_STATE.q[2] = 0.01 seq + 2 at t = seq ms.
    specs = [logplot.Spec("ROBOT_STATE.q[2]"), logplot.Spec("JOINT_CMD.tau_ff[0:2]")]
    rows, reader = logplot.stats(log, specs, "utime", start=0.1, end=0.2)
    label, n, mean, rms, std, lo, hi = rows[0]
    assert label == "ROBOT_STATE.q[2]" and n == 101
    assert lo == pytest.approx(3.0) and hi == pytest.approx(4.0) and mean == pytest.approx(3.5)
    assert rms == pytest.approx(((sum((0.01 * k + 2) ** 2 for k in range(100, 201))) / 101) ** 0.5)
    assert std == pytest.approx(statistics.pstdev([0.01 * k + 2 for k in range(100, 201)]))
    assert [r[0] for r in rows[1:]] == ["JOINT_CMD.tau_ff[0]", "JOINT_CMD.tau_ff[1]"]
    r = run_tool("qmlog", "stats", log, "ROBOT_STATE.q[2]", "--start", "0.1", "--end", "0.2")
    assert r.returncode == 0, r.stderr
    assert r.stdout.split("\n")[1].split() == ["ROBOT_STATE.q[2]", "101", "3.5", "%.6g" % rms, "%.6g" % std, "3", "4"]
    r = run_tool("qmlog", "stats", log, "ROBOT_STATE.nope")
    assert r.returncode == 2 and "has no field 'nope'" in r.stderr and "Traceback" not in r.stderr
