"""qm redrive (python/qmtools/redrive.py, tools/redrive/): a recorded lockstep run of the full
stack with a push on the end-effector, re-driven through each node: every output bit for bit;
a changed gain is reported at the first tick that differs, with the field."""

import json
import re
import struct

import pytest

from qmtools.lcmlog import SYNC_WORD
from qmtools.stack import run_stack
from tools_harness import run_tool

PORT = 7970  # 7970-7979


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    push = d / "push.toml"
    push.write_text('[[disturbance]]\nbody = "j2n6s300_end_effector"\nsite = "end_effector"\n'
                    'force = [30.0, 0.0, 0.0]\nstart = 0.5\nduration = 0.5\n')
    run = run_stack("sim_wbc_ours_lockstep", d, port=PORT, sim_duration=1.5,
                    extra_args={"hal": ["--disturbances", str(push)]}, supervisor_args=("--quiet",))
    assert run.returncode == 0, run.stderr[-3000:]
    return run.log_path, d / "sim_wbc_ours_lockstep.toml"


@pytest.mark.parametrize("process, channels", [("wbc", ["JOINT_CMD", "WBC_DEBUG"]), ("admittance", ["PROXY"]),
                                               ("estimator", ["BASE_STATE"])])
def test_every_output_is_reproduced_bit_for_bit(recorded, process, channels):
    log, launch = recorded
    r = run_tool("redrive", log, "--launch", launch, "--process", process, "--json", timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    out = json.loads(r.stdout)
    assert out["identical"]
    for c in out["channels"]:
        assert c["channel"] in channels
        assert c["compared"] == c["logged"] == 1501 and c["differing"] == 0 and c["n_missing"] == 0


def test_a_changed_gain_is_reported_at_the_first_differing_tick(recorded, tmp_path):
    log, launch = recorded
    gains = tmp_path / "gains.toml"
    # The arm's tracking stiffness of joint 2, 0.04 % up.
    gains.write_text("[gains.arm]\nKs = [370.8, 1296.5, 760.0, 102.0, 35.88, 2.32]\n")
    r = run_tool("redrive", log, "--launch", launch, "--overlay", "admittance=%s" % gains, timeout=600)
    assert r.returncode == 1, r.stdout + r.stderr
    print(r.stdout)
    line = [l for l in r.stdout.splitlines() if l.strip().startswith("JOINT_CMD")][0]
    assert "differ; first at seq " in line and "field tau_ff[" in line
    assert r.stdout.strip().endswith("DIFFERENT")
    # A key that does not act in stance (swing gains) leaves every command as it was.
    swing = tmp_path / "swing.toml"
    swing.write_text("[swing]\nkp = 351.0\n")
    r = run_tool("redrive", log, "--launch", launch, "--config-overlay", swing, timeout=600)
    assert r.returncode == 0 and "IDENTICAL" in r.stdout, r.stdout + r.stderr


def test_errors_name_the_problem(recorded, tmp_path):
    log, launch = recorded
    r = run_tool("redrive", log)
    assert r.returncode == 2 and "no launch file" in r.stderr
    r = run_tool("redrive", tmp_path / "none.lcmlog", "--launch", launch)
    assert r.returncode == 2 and "no such file" in r.stderr
    r = run_tool("redrive", log, "--launch", launch, "--overlay", "nofile")
    assert r.returncode == 2 and "bad --overlay" in r.stderr
    r = run_tool("redrive", log, "--launch", launch, "--config-overlay", tmp_path / "missing.toml")
    assert r.returncode == 2 and "no such config overlay" in r.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text("[wbc]\nno_such_key = 1\n")
    r = run_tool("redrive", log, "--launch", launch, "--config-overlay", bad)
    assert r.returncode == 2 and "no_such_key" in r.stderr and "Traceback" not in r.stderr


def test_truncated_log(recorded, tmp_path):
    log, launch = recorded
    data = log.read_bytes()
    cut = tmp_path / "cut.lcmlog"
    # Cut in the middle of the body of the first event from two thirds of the log on: a cut at a
    # fixed byte lands on an event boundary now and then (the log's length varies with the
    # heartbeats), and then nothing is truncated.
    at = data.index(struct.pack(">I", SYNC_WORD), len(data) * 2 // 3)
    _, _, _, clen, dlen = struct.unpack_from(">Iqqii", data, at)
    cut.write_bytes(data[:at + 28 + (clen + dlen) // 2])
    r = run_tool("redrive", cut, "--launch", launch, "--json", timeout=600)
    out = json.loads(r.stdout)
    assert "truncated" in out["log_warning"] and "at byte" in out["log_warning"]
    # Every command logged before the damage is reproduced (the last tick may lack its inputs).
    jc = [c for c in out["channels"] if c["channel"] == "JOINT_CMD"][0]
    assert jc["differing"] == 0 and jc["compared"] > 900 and jc["n_missing"] <= 1


def test_explain_reports_each_row_of_a_tick_and_holds_the_level_above_exactly(recorded):
    log, launch = recorded
    r = run_tool("redrive", log, "--launch", launch, "--explain", "700", "--explain", "99999", timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "--explain 99999: no such tick was solved" in r.stderr
    rows = [l.split() for l in r.stdout.splitlines() if re.match(r"  \d+ \S+ +\d+:", l)]
    tasks = {(int(f[0]), f[1]) for f in rows}
    assert (0, "floating_base_dynamics") in tasks and (2, "proxy_tracking") in tasks, tasks
    tracking = [f for f in rows if f[1] == "proxy_tracking"]
    assert len(tracking) == 12  # the 12 admittance coordinates, in order
    # Level 0 (the equations of motion) is met exactly; what the lower levels ask is what they got
    # plus the printed difference.
    for f in rows:
        asked, achieved, diff = float(f[3]), float(f[4]), float(f[5].strip("()"))
        assert abs(achieved - asked - diff) < 1e-3 * max(1.0, abs(asked))
        if f[0] == "0":
            assert abs(diff) < 1e-6 * max(1.0, abs(asked)), f
    r = run_tool("redrive", log, "--launch", launch, "--process", "admittance", "--explain", "700")
    assert r.returncode == 2 and "--explain is for --process wbc" in r.stderr


def test_the_composed_controllers_flags_become_each_nodes_own():
    from qmtools.redrive import composed_args
    args = ["--estimator-config", "e.toml", "--admittance-config", "a.toml", "--admittance-config", "a2.toml",
            "--wbc-config", "w.toml", "--robot", "r.toml", "--model", "m.xml", "--mode", "ci", "--truth",
            "--rt-priority", "79", "--cpu=0"]
    assert composed_args(args, "wbc") == ["--admittance", "a.toml", "--admittance", "a2.toml", "--config", "w.toml",
                                          "--robot", "r.toml", "--model", "m.xml", "--mode", "ci"]
    assert composed_args(args, "admittance") == ["--config", "a.toml", "--config", "a2.toml", "--robot", "r.toml",
                                                 "--model", "m.xml"]
    assert composed_args(args, "estimator") == ["--config", "e.toml", "--truth"]
