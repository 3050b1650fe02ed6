"""qmtools.looptrace (docs/performance.md): stages lined up by seq across process files, the
delay-aware "answered in time" count, and clear errors for what is not a trace."""

import pytest

from qmtools import looptrace


def write(path, rows):
    path.write_text("event,seq,t_ns\n" + "".join("%s,%d,%d\n" % r for r in rows))


def test_stages_and_answers_are_lined_up_by_seq(tmp_path):
    hal, ctl = [], []
    for k in range(10):
        t0 = k * 1_000_000
        hal += [("hal_tick_start", k, t0), ("hal_physics_done", k, t0 + 200_000),
                ("hal_state_published", k + 1, t0 + 210_000)]
        ctl += [("wbc_in", k, t0 - 700_000), ("wbc_out", k, t0 - 200_000)]
        # Every answer comes 100 us after the WBC's, except seq 4's, which misses its tick.
        hal.append(("hal_command_in", k, t0 - 100_000 if k != 4 else t0 + 50_000))
        hal.append(("hal_state_published", 0, 0))  # repeats of a seq: the first record wins
    write(tmp_path / "hal.trace.csv", hal)
    write(tmp_path / "controller.trace.csv", ctl)
    s = looptrace.summarize(looptrace.read_traces(tmp_path), skip_seconds=0.0)
    stages = {r["stage"]: r for r in s["stages"]}
    assert stages["physics step (HAL)"]["p50_us"] == pytest.approx(200.0)
    assert stages["WBC compute"]["p50_us"] == pytest.approx(500.0)
    assert stages["hop WBC -> HAL"]["n"] == 10
    assert stages["hop WBC -> HAL"]["max_us"] == pytest.approx(250.0)
    assert "stand compute" not in stages, "stages the run did not have are left out"
    assert s["ticks"] == 10 and s["answered_in_own_tick"] == 9, s  # seq 4's answer came after its tick


def test_a_file_that_is_not_a_trace_is_named(tmp_path):
    (tmp_path / "x.trace.csv").write_text("seq,t\n1,2\n")
    with pytest.raises(SystemExit, match="x.trace.csv is not a trace file"):
        looptrace.read_traces(tmp_path)
    (tmp_path / "empty").mkdir()
    with pytest.raises(SystemExit, match="no \\*.trace.csv files"):
        looptrace.read_traces(tmp_path / "empty")
