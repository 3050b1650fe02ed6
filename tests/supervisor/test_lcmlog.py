"""qmtools.lcmlog (reader, decoder) against logs written by the real lcm-logger, truncated
and corrupt files, and the qmtools.qmlog CLI (`./qm log`)."""

import io
import os
import shutil
import signal
import subprocess
import sys

import pytest

from qmtools import lcmlog
from qmtools.lcmlog import Decoder, LogReader
from supervisor_harness import BUILD_DIR, FIXTURE, TIMEOUT_S, next_url, wait_for

QMLOG = "qmtools.qmlog"  # python -m, as `./qm log` runs it
N = 500
BACKENDS = ("lcm", "python")  # lcm.EventLog with qm's checks, and qm's own parser


def seqs_on(path, channel):
    dec = Decoder()
    return [dec.decode(e.data).seq for e in LogReader(path) if e.channel == channel]


@pytest.fixture(scope="module")
def logger_log(tmp_path_factory):
    """A log written by lcm-logger: heartbeats, then N robot_state_t on channel RT."""
    if not shutil.which("lcm-logger"):
        pytest.fail("lcm-logger (liblcm-bin) is not installed")
    d = tmp_path_factory.mktemp("lcmlogger")
    path = d / "ref.lcmlog"
    url = next_url(7800)
    env = dict(os.environ, LCM_DEFAULT_URL=url)
    logger = subprocess.Popen(["lcm-logger", "-q", "-f", "--lcm-url=" + url, str(path)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    warm = subprocess.Popen([str(FIXTURE), "--name", "warm"], env=env, stdout=subprocess.DEVNULL)
    try:
        # lcm-logger flushes every 100 ms: once a heartbeat is in the file, it is subscribed.
        wait_for(lambda: path.exists() and any(True for _ in LogReader(path)), TIMEOUT_S, "lcm-logger to log")
        pub = subprocess.run([str(FIXTURE), "--name", "pub", "--traffic-count", str(N), "--traffic-channel", "RT",
                              "--exit-after-traffic"], env=env, stdout=subprocess.DEVNULL, timeout=TIMEOUT_S)
        assert pub.returncode == 0
        wait_for(lambda: (seqs_on(path, "RT") or [-1])[-1] == N - 1, TIMEOUT_S, "all RT messages in the log")
    finally:
        warm.send_signal(signal.SIGINT)
        warm.wait(TIMEOUT_S)
        logger.send_signal(signal.SIGINT)
        logger.wait(TIMEOUT_S)
    return path


def test_reads_lcm_logger_output(logger_log):
    reader = LogReader(logger_log)
    # qm's parser by default: lcm.EventLog crashes on some corrupt logs (qmtools.lcmlog).
    assert reader.backend == "python"
    events = list(reader)
    assert events == list(LogReader(logger_log, backend="lcm")), "the two readers agree on a good log"
    assert not reader.truncated and reader.warning is None and reader.skipped_bytes == 0
    assert [e.event_number for e in events] == list(range(len(events)))
    # The receive times are the LCM library's stamps, written in the order lcm-logger handled the
    # messages: two messages stamped on different paths may come 1 us out of order (measured once:
    # RT at ...455 then HEARTBEAT at ...454). A misread timestamp field would be off by far more.
    backwards = [(a.event_number, a.channel, a.timestamp, b.channel, b.timestamp)
                 for a, b in zip(events, events[1:]) if a.timestamp > b.timestamp + 1000]
    assert not backwards, "receive timestamps going back (event, channel, t, next channel, t): %s" % backwards[:5]
    assert seqs_on(logger_log, "RT") == list(range(N))
    dec = Decoder()
    names = {dec.decode(e.data).process for e in events if e.channel == "HEARTBEAT"}
    assert {"warm", "pub"} <= names
    assert reader.events_read == len(events)


@pytest.mark.parametrize("backend", BACKENDS)
def test_truncated_file(logger_log, tmp_path, backend):
    data = logger_log.read_bytes()
    full = list(LogReader(logger_log))
    last = full[-1]
    last_size = 28 + len(last.channel) + len(last.data)
    for cut, what in [(len(data) - 1, "body"), (len(data) - last_size + 10, "header"),
                      (len(data) - last_size // 2, "body")]:
        p = tmp_path / ("cut%d.lcmlog" % cut)
        p.write_bytes(data[:cut])
        reader = LogReader(p, backend=backend)
        events = list(reader)  # never raises
        assert reader.truncated, cut
        assert what in reader.warning and "truncated" in reader.warning
        # Where the incomplete event starts.
        assert "at byte %d " % (len(data) - last_size) in reader.warning, reader.warning
        assert events == full[:-1]
    # Cut exactly at an event boundary: a complete, shorter log.
    p = tmp_path / "boundary.lcmlog"
    p.write_bytes(data[:len(data) - last_size])
    reader = LogReader(p, backend=backend)
    assert list(reader) == full[:-1] and not reader.truncated
    # Empty file.
    p = tmp_path / "empty.lcmlog"
    p.write_bytes(b"")
    reader = LogReader(p, backend=backend)
    assert list(reader) == [] and not reader.truncated


def test_write_and_resync_after_garbage():
    buf = io.BytesIO()
    lcmlog.write_event(buf, 0, 100, "A", b"first")
    buf.write(b"\x00garbage\xed\xa1")  # corruption, including half a sync word
    lcmlog.write_event(buf, 1, 200, "B", b"second")
    lcmlog.write_event(buf, 2, 300, "CHANNEL_WITH_A_LONG_NAME", b"")
    buf.seek(0)
    reader = LogReader(buf)
    events = list(reader)
    assert [(e.event_number, e.timestamp, e.channel, e.data) for e in events] == [
        (0, 100, "A", b"first"), (1, 200, "B", b"second"), (2, 300, "CHANNEL_WITH_A_LONG_NAME", b"")]
    assert reader.skipped_bytes == 10
    assert not reader.truncated
    first = 28 + 1 + 5
    assert reader.corrupt_regions == [(first, 10)]
    assert "10 corrupt bytes" in reader.warning and "byte %d" % first in reader.warning


def garbage_log():
    """Events 0..5; between 1 and 2 plain garbage, between 3 and 4 a sync word followed by an
    impossible header (lcm.EventLog stops there for good)."""
    buf = io.BytesIO()
    regions = []
    for i in range(6):
        if i == 2:
            regions.append((buf.tell(), 7))
            buf.write(b"garbage")
        if i == 4:
            regions.append((buf.tell(), 28))
            buf.write(lcmlog._HEADER.pack(lcmlog.SYNC_WORD, 99, 99, -5, 3))
        lcmlog.write_event(buf, i, 100 * i, "CH%d" % i, bytes([i]) * (i + 1))
    return buf.getvalue(), regions


@pytest.mark.parametrize("backend", BACKENDS)
def test_corrupt_regions_are_skipped_and_reported_with_their_offsets(tmp_path, backend):
    data, regions = garbage_log()
    p = tmp_path / "corrupt.lcmlog"
    p.write_bytes(data)
    reader = LogReader(p, backend=backend)
    events = list(reader)
    assert [(e.event_number, e.channel, e.data) for e in events] == [
        (i, "CH%d" % i, bytes([i]) * (i + 1)) for i in range(6)]
    assert reader.corrupt_regions == regions
    assert reader.skipped_bytes == sum(n for _, n in regions)
    assert not reader.truncated and "byte %d" % regions[0][0] in reader.warning
    # Corrupt and then truncated: both reported.
    p.write_bytes(data[:-2])
    reader = LogReader(p, backend=backend)
    assert len(list(reader)) == 5 and reader.truncated and reader.corrupt_regions == regions
    assert "truncated" in reader.warning and "corrupt" in reader.warning


def test_backends_are_chosen_by_source():
    assert LogReader(io.BytesIO(b"")).backend == "python"
    with pytest.raises(ValueError):
        LogReader(io.BytesIO(b""), backend="lcm")
    with pytest.raises(ValueError):
        LogReader("x.lcmlog", backend="fast")


def test_small_chunks_straddle_boundaries(logger_log):
    assert list(LogReader(logger_log, chunk_size=7, backend="python")) == list(LogReader(logger_log))


def test_decoder_uses_fingerprint_not_channel():
    import qm
    msg = qm.robot_state_t()
    msg.seq = 42
    dec = Decoder()
    assert dec.type_of(msg.encode()) is qm.robot_state_t
    assert dec.decode(msg.encode()).seq == 42
    assert len(dec.types) >= 9
    assert dec.decode(b"\x00" * 16) is None
    assert dec.decode(msg.encode()[:20]) is None  # corrupt payload: undecodable, no exception


def qmlog(*args):
    return subprocess.run([sys.executable, "-m", QMLOG, "--build-dir", str(BUILD_DIR), *map(str, args)],
                          capture_output=True, text=True, timeout=TIMEOUT_S)


def test_qmlog_summary(logger_log):
    out = qmlog("summary", logger_log)
    assert out.returncode == 0, out.stderr
    rt = [l for l in out.stdout.splitlines() if l.startswith("RT ")]
    assert len(rt) == 1 and " %d " % N in rt[0] and "robot_state_t" in rt[0] and "0..%d" % (N - 1) in rt[0]
    assert "HEARTBEAT" in out.stdout and "time span" in out.stdout
    assert "WARNING" not in out.stdout


def test_qmlog_summary_warns_on_truncation(logger_log, tmp_path):
    p = tmp_path / "cut.lcmlog"
    p.write_bytes(logger_log.read_bytes()[:-3])
    out = qmlog("summary", p)
    assert out.returncode == 0
    assert "WARNING: log truncated" in out.stdout


def test_qmlog_dump(logger_log):
    out = qmlog("dump", logger_log, "--channel", "R.", "--limit", 3, "--fields", "seq,utime")
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert len(lines) == 3
    for i, l in enumerate(lines):
        assert " RT " in l and "robot_state_t" in l and l.endswith("seq=%d utime=%d" % (i, i * 1000))
    hb = qmlog("dump", logger_log, "--channel", "HEARTBEAT", "--limit", 1)
    assert "process=" in hb.stdout and "status='ok'" in hb.stdout


def test_qmlog_help_and_errors(tmp_path):
    for args in (["--help"], ["summary", "--help"], ["dump", "--help"]):
        out = qmlog(*args)
        assert out.returncode == 0 and "usage" in out.stdout.lower()
    assert qmlog("summary", tmp_path / "nope.lcmlog").returncode == 2
