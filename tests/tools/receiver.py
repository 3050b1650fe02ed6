"""A test receiver: subscribes to every channel of an LCM URL with an unbounded subscription queue
(LCM's default of 30 drops messages whenever the handling thread is descheduled, as lcm-logger 1.3.1
does at a few kHz on a loaded machine), prints "ready", then records every message's channel, seq
(the int64 after the fingerprint) and monotonic arrival time [us] until it has `count` messages or
`timeout` s have passed; writes them to `out` as lines "channel seq t_us".

    python receiver.py URL OUT COUNT TIMEOUT_S
"""

import struct
import sys
import time

import lcm


def main():
    url, out, count, timeout = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
    got = []
    clock = time.monotonic_ns
    seq = struct.Struct(">q")

    def on(channel, data):
        got.append((channel, seq.unpack_from(data, 8)[0] if len(data) >= 16 else -1, clock() // 1000))

    # The largest socket receive buffer the kernel grants by default (net.core.rmem_max, 4 MiB here).
    lc = lcm.LCM(url + ("&" if "?" in url else "?") + "recv_buf_size=4194304")
    sub = lc.subscribe("^(?!PROBE$).*", on)
    sub.set_queue_capacity(0)  # unbounded
    lc.subscribe("PROBE", lambda c, d: None)
    print("ready", flush=True)
    deadline = time.monotonic() + timeout
    while len(got) < count and time.monotonic() < deadline:
        lc.handle_timeout(100)
    with open(out, "w") as f:
        for c, s, t in got:
            f.write("%s %d %d\n" % (c, s, t))
    return 0


if __name__ == "__main__":
    sys.exit(main())
