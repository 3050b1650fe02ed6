"""qmtools.bench's reading of the host's steal time (/proc/stat), the one counter that names a
stall of the whole guest (docs/performance.md), and its ee_push rows against issue 14's targets."""

import os

from pathlib import Path

from qmtools.bench import ee_push_rows, host_steal_ms, steal_between, steal_text, with_host_steal

TICK_MS = 1000.0 / os.sysconf("SC_CLK_TCK")

STAT = """cpu  100 2 30 400 5 0 6 14 0 0
cpu0 50 1 15 200 2 0 3 5 0 0
cpu1 50 1 15 200 3 0 3 9 0 0
intr 12345 0 0
ctxt 999
"""


def test_reads_the_steal_field_of_each_cpu_and_not_the_total():
    assert host_steal_ms(STAT) == {0: 5 * TICK_MS, 1: 9 * TICK_MS}


def test_a_kernel_that_does_not_count_steal_gives_none():
    assert host_steal_ms("cpu  1 2 3 4\ncpu0 1 2 3 4\n") is None


def test_steal_between_two_readings_by_cpu():
    assert steal_between({0: 10.0, 1: 20.0}, {0: 30.0, 1: 20.0}) == [20.0, 0.0]
    assert steal_between(None, {0: 1.0}) is None


def test_a_run_gets_its_steal_and_the_table_two_cpus():
    result, steal = with_host_steal(lambda: 42)
    assert result == 42
    assert steal is None or all(v >= 0 for v in steal)
    assert steal_text([20.0, 30.0, 5.0]) == "20 / 30 ms"
    assert steal_text(None) == "n/a" and steal_text([10.0]) == "n/a"


def test_this_linux_machine_counts_steal_for_cpu_0():
    # Every Linux kernel since 2.6.11 writes the steal field; on one that does, CPU 0 must be read.
    fields = Path("/proc/stat").read_text().splitlines()[1].split()
    if len(fields) <= 8:
        return
    r = host_steal_ms()
    assert r is not None and 0 in r and all(v >= 0 for v in r.values())


def _rt_run(dpp, ratio, fell=False, tripped=False, missed=10):
    return {"overshoot_difference_pp": dpp, "peak_deviation_ratio": ratio, "fell": fell,
            "watchdog_tripped": tripped, "missed_ticks": missed, "host_steal_ms": [10.0, 20.0]}


def test_ee_push_rows_give_the_median_and_the_worst_run_against_lockstep():
    rows = ee_push_rows({"realtime": [_rt_run(0.2, 1.01), _rt_run(-1.5, 0.97), _rt_run(0.0, 1.0)]})
    figures = {what.split(":")[1].strip(): fig for what, fig, _ in rows}
    assert rows[0][0].startswith("ee_push realtime x3")
    assert figures["|overshoot - lockstep's| median / worst"] == "0.20 / 1.50 pp"
    assert figures["|peak deviation / lockstep's - 1| median / worst"] == "1.0 / 3.0 %"
    assert figures["runs fallen / watchdog tripped / missed ticks (median)"] == "0 / 0 / 10"


def test_a_fallen_run_and_a_run_without_a_figure_count_as_failures():
    # A fallen run's overshoot is of its own peak and may read 0: it must still count as a failure.
    rows = ee_push_rows({"realtime": [_rt_run(0.0, 1.0, fell=True, tripped=True, missed=400), _rt_run(0.0, 1.0)]})
    figures = {what.split(":")[1].strip(): fig for what, fig, _ in rows}
    assert figures["|overshoot - lockstep's| median / worst"] == "inf / inf pp"
    assert figures["|peak deviation / lockstep's - 1| median / worst"] == "inf / inf %"
    assert figures["runs fallen / watchdog tripped / missed ticks (median)"] == "1 / 1 / 205"
    assert rows[-1][1] == "10 / 20 ms*, 10 / 20 ms"
    rows = ee_push_rows({"realtime": [_rt_run(None, None, missed=None), _rt_run(0.3, 1.02, missed=None)]})
    figures = {what.split(":")[1].strip(): fig for what, fig, _ in rows}
    assert figures["|overshoot - lockstep's| median / worst"] == "inf / inf pp"
    assert figures["runs fallen / watchdog tripped / missed ticks (median)"] == "0 / 0 / n/a"
