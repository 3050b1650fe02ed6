"""qmtools.bench's reading of the host's steal time (/proc/stat), the one counter that names a
stall of the whole guest (docs/performance.md)."""

import os

from qmtools.bench import host_steal_ms, steal_between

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


def test_this_machine_reads_or_says_it_cannot():
    r = host_steal_ms()
    assert r is None or (r and all(v >= 0 for v in r.values()))
