"""Logs that last: the supervisor's log split by size ($QM_LOG_SPLIT_MB) or by time
($QM_LOG_SPLIT_S) into <stem>.0001.lcmlog, ... : each part a complete log on its own, together
every event of the run once, in order."""

import struct

import pytest

from qmtools.lcmlog import LogReader
from qmtools.stack import run_stack
from tools_harness import run_tool

PORT = 7985  # 7985-7989


def parts_of(log_path):
    stem = str(log_path)[:-len(".lcmlog")]
    parts = []
    i = 1
    from pathlib import Path
    while Path("%s.%04d.lcmlog" % (stem, i)).exists():
        parts.append(Path("%s.%04d.lcmlog" % (stem, i)))
        i += 1
    return parts


def check_parts(run):
    assert run.returncode == 0, run.stderr[-3000:]
    assert not run.log_path.exists(), "with a split, the parts are written instead of the path"
    parts = parts_of(run.log_path)
    assert len(parts) >= 2, parts
    assert "log split into %d files" % len(parts) in run.stderr
    seqs, spans, sizes = [], [], []
    for p in parts:
        reader = LogReader(p)
        events = list(reader)
        assert reader.warning is None, (p, reader.warning)
        assert [e.event_number for e in events] == list(range(len(events)))
        seqs += [struct.unpack_from(">q", e.data, 8)[0] for e in events if e.channel == "ROBOT_STATE"]
        spans.append((events[-1].timestamp - events[0].timestamp) / 1e6)
        sizes.append(p.stat().st_size)
    # The HAL repeats state 0 every 20 ms until the controller, which may subscribe after the
    # first one went out, answers it (HalNode::wait_for_first_command); every later state goes
    # out once.
    repeats_of_first = 0
    while repeats_of_first + 1 < len(seqs) and seqs[repeats_of_first + 1] == 0:
        repeats_of_first += 1
    seqs = seqs[repeats_of_first:]
    assert seqs == list(range(len(seqs))) and len(seqs) == 2001, "every state once, in order, across the parts"
    return parts, spans, sizes


def test_split_by_size(tmp_path, monkeypatch):
    monkeypatch.setenv("QM_LOG_SPLIT_MB", "0.5")
    run = run_stack("sim_stand_lockstep", tmp_path, port=PORT, sim_duration=2, supervisor_args=("--quiet",))
    parts, spans, sizes = check_parts(run)
    assert all(s <= 512 * 1024 for s in sizes), sizes
    assert all(s > 400 * 1024 for s in sizes[:-1]), sizes
    # Every tool reads a part like any log.
    r = run_tool("spy", "--once", "--json", "--log", parts[1])
    assert r.returncode == 0, r.stderr


def test_split_by_time(tmp_path, monkeypatch):
    # The split is on the log's (wall-clock) timestamps, and this lockstep run of 2 simulated
    # seconds lasts however long the machine takes: 0.43 s on a machine where the stand loop
    # runs 4.65 times faster than real time (./qm bench, 2026-12-23), where a 0.5 s split made one
    # part. A split of 0.05 s gives two parts up to 20 times real time.
    monkeypatch.setenv("QM_LOG_SPLIT_S", "0.05")
    run = run_stack("sim_stand_lockstep", tmp_path, port=PORT + 1, sim_duration=2, supervisor_args=("--quiet",))
    parts, spans, sizes = check_parts(run)
    assert all(s < 0.05 for s in spans), spans


def test_a_bad_split_value_is_named(tmp_path, monkeypatch):
    monkeypatch.setenv("QM_LOG_SPLIT_MB", "lots")
    run = run_stack("sim_stand_lockstep", tmp_path, port=PORT + 2, sim_duration=1, supervisor_args=("--quiet",))
    assert run.returncode != 0 and "QM_LOG_SPLIT_MB" in run.stderr and "positive number" in run.stderr
