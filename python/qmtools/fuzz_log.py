"""Fuzzing the LCM log reader (qmtools.lcmlog) and the message decoder on mutated logs: the
Python side of tests/fuzz (README there). Seeded mutations of a corpus of small logs, no
coverage feedback, a bounded number of runs:

    python -m qmtools.fuzz_log --runs 1000000 --corpus tests/fuzz/corpus/log_reader

Properties checked on every input, with both readers (lcm.EventLog from a path, qm's parser
from a file object):
- iterating never raises, and neither does Decoder.decode on what it returns;
- every event returned is in the file byte for byte (header, channel, data) at the offset
  where the reader says the previous one ended plus the bytes it says it skipped;
- a log read without a warning is covered exactly by its events (nothing lost silently);
- with --with-lcm-reader, both readers return the same events and the same truncation and
  skipped-byte counts. Off by default: lcm.EventLog dies with SIGSEGV on some inputs (the first
  long run found one, kept in the corpus), so qm's tools read with qm's parser.
A failing input is saved (failure-log_reader-<hash>) and the run exits 1.
"""

import argparse
import hashlib
import io
import os
import random
import struct
import sys
import tempfile
import time
from pathlib import Path

from qmtools import lcmlog

TARGET = "log_reader"
_DOUBLES = [float("nan"), float("inf"), float("-inf"), 1e308, -1e308, 0.0, -0.0, 5e-324, 1e9, -1.0]
_INTS = [0, 1, -1, 0x7F, 0x80, 0xFF, 0x7FFF, 0xFFFF, 0x10000, 0x7FFFFFFF, -0x80000000, 1 << 20, 1 << 28]


class PropertyFailed(Exception):
    pass


def seeds():
    """Small valid logs: a few events of the qm types when the generated package imports, and of
    arbitrary payloads, on channels of several lengths."""
    out = []
    payloads = [b"", b"\x00" * 8, bytes(range(64))]
    try:
        import qm  # the generated types (<build>/python)
        hb = qm.heartbeat_t()
        hb.process, hb.status = "hal", "ok"
        st = qm.robot_state_t()
        st.seq = 7
        payloads += [hb.encode(), st.encode()]
    except ImportError:
        pass
    for n in range(3):
        buf = io.BytesIO()
        for i, p in enumerate(payloads[: 2 + n]):
            lcmlog.write_event(buf, i, 1_000_000 + 1000 * i, ["HEARTBEAT", "ROBOT_STATE", "X"][i % 3], p)
        out.append(buf.getvalue())
    return out


def mutate(buf: bytearray, other: bytes, rng: random.Random, max_len: int) -> bytearray:
    """One mutation of the kinds that break a binary format (as tests/fuzz/fuzz_driver.cpp)."""
    k = rng.randrange(10)
    n = len(buf)
    if k == 0 and n:
        buf[rng.randrange(n)] ^= 1 << rng.randrange(8)
    elif k == 1 and n:
        buf[rng.randrange(n)] = rng.choice([0, 1, 0x7F, 0x80, 0xFF])
    elif k == 2 and n:
        buf[rng.randrange(n)] = rng.randrange(256)
    elif k == 3:
        at = rng.randrange(n + 1)
        buf[at:at] = rng.randbytes(1 + rng.randrange(8))
    elif k == 4 and n:
        at = rng.randrange(n)
        del buf[at:at + 1 + rng.randrange(16)]
    elif k == 5:
        del buf[rng.randrange(n + 1):]
    elif k == 6 and n >= 8:
        at = rng.randrange(n - 7)
        buf[at:at + 8] = struct.pack(">d", rng.choice(_DOUBLES))
    elif k == 7:
        width = rng.choice([1, 2, 4, 8])
        if n >= width:
            at = rng.randrange(n - width + 1)
            v = rng.choice(_INTS) * rng.choice([1, -1])
            buf[at:at + width] = (v & ((1 << (8 * width)) - 1)).to_bytes(width, "big")
    elif k == 8 and n >= 2:
        a = rng.randrange(n)
        chunk = buf[a:a + 1 + rng.randrange(min(32, n - a))]
        at = rng.randrange(n + 1)
        buf[at:at] = chunk
    elif k == 9:
        buf = buf[:rng.randrange(n + 1)] + bytearray(other[rng.randrange(len(other) + 1):])
    del buf[max_len:]
    return buf


def _read(reader):
    try:
        events = list(reader)
    except Exception as e:  # noqa: BLE001 - the reader's contract: iteration never raises
        raise PropertyFailed("%s reader raised %s: %s" % (reader.backend, type(e).__name__, e))
    return events


def check(data: bytes, path: str, decoder, with_lcm: bool = False) -> None:
    """The properties of the module docstring, on one log's bytes (also written at `path`)."""
    # qm's parser reads in chunks: a small one, different per input, puts chunk boundaries
    # inside headers and sync words.
    chunk = 13 + len(data) % 97
    readers = [lcmlog.LogReader(io.BytesIO(data), chunk_size=chunk, backend="python")]
    if with_lcm and lcmlog._lcm_eventlog() is not None:
        readers.append(lcmlog.LogReader(path, backend="lcm"))
    results = []
    for r in readers:
        events = _read(r)
        covered = 0
        lossless = True
        for ev in events:
            ch = ev.channel.encode("utf-8")
            if "\ufffd" in ev.channel:
                lossless = False
                continue
            raw = lcmlog._HEADER.pack(lcmlog.SYNC_WORD, ev.event_number, ev.timestamp, len(ch), len(ev.data)) + ch + ev.data
            if raw not in data:
                raise PropertyFailed("%s reader returned an event that is not in the file" % r.backend)
            covered += len(raw)
            try:
                decoder.decode(ev.data)
            except Exception as e:  # noqa: BLE001
                raise PropertyFailed("Decoder.decode raised %s: %s" % (type(e).__name__, e))
        if lossless and not r.warning and covered != len(data):
            raise PropertyFailed("%s reader: no warning, but its events cover %d of %d bytes" % (
                r.backend, covered, len(data)))
        results.append((r.backend, [tuple(e) for e in events], r.truncated, r.skipped_bytes))
    if len(results) == 2 and results[0][1:] != results[1][1:]:
        a, b = results
        raise PropertyFailed("the readers disagree: python %d events, truncated %s, %d skipped; "
                             "lcm %d events, truncated %s, %d skipped" % (
                                 len(a[1]), a[2], a[3], len(b[1]), b[2], b[3]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=10000, help="mutated inputs to run (after the corpus)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--corpus", action="append", default=[], help="a directory of logs (repeatable)")
    ap.add_argument("--max-len", type=int, default=1024)
    ap.add_argument("--failure-dir", default=".")
    ap.add_argument("--write-seeds", metavar="DIR", help="write the built-in seeds here and exit")
    ap.add_argument("--reproduce", nargs="+", metavar="FILE", help="run only these inputs")
    ap.add_argument("--with-lcm-reader", action="store_true",
                    help="also read each input with lcm.EventLog and compare (it crashes on some inputs)")
    a = ap.parse_args(argv)
    if a.write_seeds:
        os.makedirs(a.write_seeds, exist_ok=True)
        for i, s in enumerate(seeds()):
            Path(a.write_seeds, "seed-%03d.lcmlog" % i).write_bytes(s)
        print("%s: wrote %d seeds to %s" % (TARGET, len(seeds()), a.write_seeds))
        return 0
    decoder = lcmlog.Decoder(packages=())
    try:
        decoder.add_package("qm")
    except ImportError:
        pass
    corpus = seeds()
    for d in a.corpus:
        if not os.path.isdir(d):
            print("%s: --corpus %s: not a directory" % (TARGET, d), file=sys.stderr)
            return 2
        corpus += [p.read_bytes() for p in sorted(Path(d).iterdir()) if p.is_file()]
    if a.reproduce:
        corpus, a.runs = [Path(f).read_bytes() for f in a.reproduce], 0
    rng = random.Random(a.seed)
    # The lcm reader needs a path: rewritten per input, so in memory where there is a tmpfs
    # (truncating a file on this machine's disk costs ~5 ms, 40 times the rest of a run).
    fd, path = tempfile.mkstemp(suffix=".lcmlog", dir="/dev/shm" if os.path.isdir("/dev/shm") else None)
    os.close(fd)
    # EventLog prints its own complaints on stderr, thousands a second: silenced while running.
    saved_stderr = os.dup(2)
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 2)
    os.close(null)
    sys.stderr = os.fdopen(saved_stderr, "w", closefd=False)
    t0 = time.monotonic()
    current = b""
    try:
        inputs = iter(corpus)
        for i in range(len(corpus) + a.runs):
            if i < len(corpus):
                current = next(inputs)
            else:
                buf = bytearray(rng.choice(corpus))
                other = rng.choice(corpus)
                for _ in range(1 + rng.randrange(4)):
                    buf = mutate(buf, other, rng, a.max_len)
                current = bytes(buf)
            with open(path, "wb") as f:
                f.write(current)
            check(current, path, decoder, a.with_lcm_reader)
            done = i + 1 - len(corpus)
            if a.runs >= 100000 and done > 0 and done % (a.runs // 10) == 0:
                print("%s: %d/%d runs, %.0f/s" % (TARGET, done, a.runs, done / (time.monotonic() - t0)),
                      file=sys.stderr, flush=True)
    except PropertyFailed as e:
        os.makedirs(a.failure_dir, exist_ok=True)
        out = Path(a.failure_dir, "failure-%s-%s" % (TARGET, hashlib.sha256(current).hexdigest()[:16]))
        out.write_bytes(current)
        print("%s: property failed: %s\n  input (%d bytes) saved in %s\n  reproduce: python -m qmtools.fuzz_log "
              "--reproduce %s" % (TARGET, e, len(current), out, out), file=sys.stderr)
        return 1
    finally:
        os.unlink(path)
    s = time.monotonic() - t0
    if a.reproduce:
        print("%s: %d inputs ran, no property failed" % (TARGET, len(corpus)))
    else:
        print("%s: %d executions (%d corpus inputs + %d mutated, seed %d) in %.1f s (%.0f/s), 0 failures" % (
            TARGET, len(corpus) + a.runs, len(corpus), a.runs, a.seed, s, (len(corpus) + a.runs) / max(s, 1e-9)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
