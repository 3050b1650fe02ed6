"""The first closed loop under the supervisor: qm_hal (sim) + qm_stand over real LCM, asserted
from the log the supervisor recorded."""

import os
import re
import signal
import tomllib

import subprocess

import pytest

from qmtools.stack import (BUILD_DIR, SOURCE_DIR, Log, Run, derive_launch, kill, latest_heartbeat,
                   lcm_url, non_finite_fields, run_stack, wait_for)

NOMINAL = tomllib.loads((SOURCE_DIR / "config" / "robot.toml").read_text())["nominal"]


def counter(heartbeat, name):
    return heartbeat.counter_value[heartbeat.counter_name.index(name)]


def test_stands_for_5_simulated_seconds_in_lockstep(tmp_path):
    run = run_stack("sim_stand_lockstep", tmp_path, port=7811, sim_duration=5)
    assert run.returncode == 0, run.stderr[-3000:]
    log = Log(run.log_path)
    assert not log.reader.truncated, log.reader.warning

    truth = log.channel("SIM_TRUTH")
    assert len(truth) >= 5000
    z0 = NOMINAL["base_position"][2]
    worst = max(abs(t.base_position[2] - z0) for t in truth)
    assert worst < 0.02, "trunk left the 2 cm band around its nominal height: %.4f m" % worst

    states = log.channel("ROBOT_STATE")
    state_seqs = sorted({s.seq for s in states})
    assert state_seqs == list(range(0, 5001)), "HAL ticks missing from the log"
    cmd_seqs = [c.seq for c in log.channel("JOINT_CMD")]
    assert len(cmd_seqs) == len(set(cmd_seqs)), "a state was answered twice"
    # The answer to the very last state may come after the HAL stopped; every other one is there.
    assert set(range(0, 5000)) <= set(cmd_seqs)

    hal = log.heartbeats("hal")[-1]
    assert hal.timeouts == 0, "lockstep timeouts: %d" % hal.timeouts
    assert hal.ticks == 5000
    assert counter(hal, "watchdog_trips") == 0
    assert counter(hal, "rejected_commands") == 0

    for channel, msgs in log.messages.items():
        for m in msgs:
            assert m is not None, "undecodable message on " + channel
            bad = non_finite_fields(m)
            assert not bad, "%s: non-finite %s" % (channel, bad[:5])


def test_two_lockstep_runs_give_identical_robot_states(tmp_path):
    payloads = []
    for i in range(2):
        d = tmp_path / ("run%d" % i)
        d.mkdir()
        run = run_stack("sim_stand_lockstep", d, port=7812 + i, sim_duration=2)
        assert run.returncode == 0, run.stderr[-3000:]
        log = Log(run.log_path)
        by_seq = {}
        for raw, msg in zip(log.raw["ROBOT_STATE"], log.channel("ROBOT_STATE")):
            # The HAL repeats state 0 until the controller answers: the same bytes each time.
            assert by_seq.setdefault(msg.seq, raw) == raw
        payloads.append([by_seq[k] for k in sorted(by_seq)])
    assert len(payloads[0]) == 2001
    assert payloads[0] == payloads[1]


def test_realtime_loop_stands_and_reports_its_timing(tmp_path):
    run = run_stack("sim_stand_realtime", tmp_path, port=7814, sim_duration=2)
    assert run.returncode == 0, run.stderr[-3000:]
    log = Log(run.log_path)
    truth = log.channel("SIM_TRUTH")
    z0 = NOMINAL["base_position"][2]
    assert max(abs(t.base_position[2] - z0) for t in truth) < 0.02
    hal = log.heartbeats("hal")[-1]
    assert hal.ticks == 2000
    # Realtime counts late ticks instead of waiting; their number is reported, not asserted. What
    # must hold: the controller answered every state once, and the HAL measured those answers.
    cmd_seqs = [c.seq for c in log.channel("JOINT_CMD")]
    assert len(cmd_seqs) == len(set(cmd_seqs))
    assert set(range(0, 2000)) <= set(cmd_seqs)
    # The heartbeat's latency window can be empty in the final one; the run-wide figure the HAL
    # prints at exit counts every answer that came in time for its tick.

    measured = re.search(r"state-to-command latency \[us\] p50 ([0-9.]+) .*\(n=(\d+)\)", run.stderr)
    assert measured, run.stderr[-2000:]
    # n counts the answers that came in time, which depends on the machine's load: it is
    # reported (a benchmark's business), only required to be a measurement at all.
    assert float(measured.group(1)) > 0 and int(measured.group(2)) > 0
    assert max(h.latency_p50_us for h in log.heartbeats("hal")) > 0
    assert "overruns" in run.stderr


def test_with_a_one_tick_delay_the_latency_is_the_answers_arrival(tmp_path):
    # With the declared delay the HAL sleeps once its tick's own answer is in, and handles the
    # answer to the state it just published at the next deadline. The latency must be the
    # answer's arrival (LCM's receive stamp): the stand controller answers within a few hundred
    # us, where the handling time would read as most of the 1 ms period.
    run = run_stack("sim_stand_realtime", tmp_path, port=7821, sim_duration=2,
                    extra_args={"hal": ["--command-delay-ticks", "1"]})
    assert run.returncode == 0, run.stderr[-3000:]
    measured = re.search(r"state-to-command latency \[us\] p50 ([0-9.]+) .*\(n=(\d+)\)", run.stderr)
    assert measured, run.stderr[-2000:]
    assert int(measured.group(2)) > 1000, "most of 2000 answers come in time on an idle machine"
    assert 0 < float(measured.group(1)) < 500, run.stderr[-2000:]


def test_stale_commands_put_the_hal_in_damping(tmp_path):
    launch = derive_launch("sim_stand_realtime", tmp_path, {"hal": ["--duration", "60"]})
    run = Run(launch, tmp_path / "run.lcmlog", port=7815)
    stand = wait_for(lambda: latest_heartbeat(run.log_path, "stand"), 60, "the stand controller")
    wait_for(lambda: (latest_heartbeat(run.log_path, "hal") or stand).ticks > 300, 60, "300 HAL ticks")
    kill(stand.pid, signal.SIGSTOP)  # the controller goes silent, without dying
    try:
        hal = wait_for(lambda: (lambda h: h if h and counter(h, "watchdog_trips") else None)(
            latest_heartbeat(run.log_path, "hal")), 30, "the watchdog to trip")
    finally:
        kill(stand.pid, signal.SIGCONT)
    assert "watchdog" in hal.status
    run.proc.send_signal(signal.SIGINT)
    run.wait()
    # Ctrl-C ends the run cleanly, but with the HAL in its latched damping: exit 3, named.
    assert run.returncode == 3, run.stderr[-3000:]
    assert "DEGRADED: process 'hal' ended in a safe or fallback mode: watchdog" in run.stderr, run.stderr[-3000:]
    log = Log(run.log_path)
    assert not log.reader.truncated, "Ctrl-C left a truncated log: %s" % log.reader.warning
    states = log.channel("ROBOT_STATE")
    assert states[-1].hal_state == states[-1].HAL_DAMPING, "damping is latched until restart"


def test_a_killed_process_stops_the_run_and_is_named(tmp_path):
    launch = derive_launch("sim_stand_lockstep", tmp_path, {"hal": ["--duration", "600"]})
    run = Run(launch, tmp_path / "run.lcmlog", port=7816)
    stand = wait_for(lambda: latest_heartbeat(run.log_path, "stand"), 60, "the stand controller")
    hal = wait_for(lambda: (lambda h: h if h and h.ticks > 500 else None)(
        latest_heartbeat(run.log_path, "hal")), 60, "500 HAL ticks")
    kill(stand.pid)
    run.wait()
    assert run.returncode != 0
    assert "'stand'" in run.stderr.splitlines()[-1] or any(
        "FAILED" in l and "'stand'" in l for l in run.stderr.splitlines()), run.stderr[-2000:]
    with pytest.raises(ProcessLookupError):
        os.kill(hal.pid, 0)  # the supervisor stopped the rest
    log = Log(run.log_path)
    assert not log.reader.truncated, log.reader.warning
    assert len(log.channel("ROBOT_STATE")) > 500
    assert all(m is not None for msgs in log.messages.values() for m in msgs)


def test_scheduled_disturbance_acts_exactly_in_its_window(tmp_path):
    scenario = tmp_path / "push.toml"
    scenario.write_text('[[disturbance]]\nbody = "base"\nforce = [30.0, 0.0, 0.0]\n'
                        'start = 2.0\nduration = 0.5\n')
    run = run_stack("sim_stand_lockstep", tmp_path, port=7817, sim_duration=3,
                    extra_args={"hal": ["--disturbances", str(scenario)]})
    assert run.returncode == 0, run.stderr[-3000:]
    pushed = [t.utime for t in Log(run.log_path).channel("SIM_TRUTH") if t.disturbance_force[0] != 0]
    # SIM_TRUTH at utime t reports the wrench acting on the step that starts at t: the 500 steps
    # starting at 2.000 .. 2.499 s.
    assert pushed == list(range(2000000, 2500000, 1000))


def test_lcm_disturbance_acts_and_an_unknown_body_is_refused_without_a_crash(tmp_path):
    launch = derive_launch("sim_stand_lockstep", tmp_path, {"hal": ["--duration", "15"]})
    run = Run(launch, tmp_path / "run.lcmlog", port=7818)
    wait_for(lambda: latest_heartbeat(run.log_path, "hal"), 60, "the HAL")
    env = dict(os.environ, LCM_DEFAULT_URL=lcm_url(7818))
    disturb = str(BUILD_DIR / "bin" / "qm_disturb")
    subprocess.run([disturb, "--body", "no_such_body", "--force", "10,0,0", "--start", "0", "--id", "7"],
                   env=env, check=True, timeout=30)
    # Started in the past: acts from its arrival until the run ends.
    subprocess.run([disturb, "--body", "base", "--force", "30,0,0", "--start", "0", "--duration", "100",
                    "--id", "8"], env=env, check=True, timeout=30)
    run.wait()
    assert run.returncode == 0, run.stderr[-3000:]
    assert "unknown body 'no_such_body'" in run.stderr
    log = Log(run.log_path)
    hal = log.heartbeats("hal")[-1]
    assert counter(hal, "rejected_disturbances") >= 1
    assert counter(hal, "disturbances") >= 1
    assert hal.ticks == 15000, "the HAL kept running after the bad disturbance"
    forces = [t.disturbance_force[0] for t in log.channel("SIM_TRUTH")]
    assert forces[-1] == 30.0
    assert set(forces) == {0.0, 30.0}
