#!/usr/bin/env python3
"""qm CAN bus decoder: turns candump logs, or live SocketCAN buses, into readable frames of the
protocols of can/CAN_PROTOCOL.md (leg motors, arm actuators + wrist F/T, IMU).

    python -m qmtools.candecode candump.log       # a `candump -L` log (or candump's default format)
    python -m qmtools.candecode --live vcan0 vcan4   # live buses (needs a kernel with SocketCAN)
    python -m qmtools.candecode candump.log --bus leg_rf --summary

The bus layout (which interface is which bus, motor ids, field ranges) comes from
config/can_vcan.toml (--layout to choose another). Python only (stdlib), an implementation
independent of the C++ codecs, so it also cross-checks them in the vcan tests.
"""

import argparse
import re
import socket
import struct
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from qmtools.paths import SOURCE_DIR

DEFAULT_LAYOUT = SOURCE_DIR / "config" / "can_vcan.toml"
BUS_NAMES = ["leg_rf", "leg_lf", "leg_rh", "leg_lh", "arm", "imu"]
LEG_JOINTS = ["HAA", "HFE", "KFE"]
LEGS = ["RF", "LF", "RH", "LH"]


@dataclass
class Frame:
    iface: str
    can_id: int
    data: bytes
    time: float = 0.0
    rtr: bool = False
    error: bool = False


@dataclass
class Decoded:
    kind: str          # "motor_cmd", "motor_reply", "motor_special", "arm_torque", ... or "unknown"
    device: str = ""
    fields: dict = field(default_factory=dict)
    ok: bool = True
    why: str = ""

    def text(self):
        if not self.ok:
            return "MALFORMED (%s)" % self.why
        vals = " ".join("%s=%s" % (k, ("%.5g" % v) if isinstance(v, float) else v) for k, v in self.fields.items())
        return "%s %s %s" % (self.kind, self.device, vals)


class Layout:
    def __init__(self, path=DEFAULT_LAYOUT):
        cfg = tomllib.loads(Path(path).read_text())
        self.bus_of_iface = {cfg["buses"][b]: b for b in BUS_NAMES}
        legs = cfg["legs"]
        self.motor_ids = [int(i) for i in legs["motor_ids"]]
        self.reply_id = int(legs.get("reply_id", 0))
        self.models = [cfg["motor_model"][m] for m in legs["models"]]


def u2f(u, lo, hi, bits):
    return lo + u * (hi - lo) / ((1 << bits) - 1)


def _model_ranges(model):
    return {k: tuple(model[k]) for k in ("position", "velocity", "kp", "kd", "torque")}


def decode(frame, layout):
    """One frame -> Decoded, by the protocol of the bus it was seen on."""
    bus = layout.bus_of_iface.get(frame.iface)
    d = frame.data
    if frame.error:
        return Decoded("error_frame", frame.iface, {"class": "0x%X" % frame.can_id})
    if bus is None:
        return Decoded("unknown", frame.iface, ok=False, why="interface is not in the layout")
    if frame.rtr:
        return Decoded("unknown", bus, ok=False, why="remote frame")
    bad = lambda why: Decoded("unknown", bus, ok=False, why=why)
    if bus.startswith("leg_"):
        leg = LEGS[BUS_NAMES.index(bus)]
        if frame.can_id in layout.motor_ids:
            k = layout.motor_ids.index(frame.can_id)
            name = "%s_%s" % (leg, LEG_JOINTS[k])
            if len(d) != 8:
                return bad("motor command of %d bytes, not 8" % len(d))
            if d[:7] == b"\xff" * 7 and d[7] in (0xFC, 0xFD, 0xFE):
                return Decoded("motor_special", name, {"what": {0xFC: "enter_motor_mode", 0xFD: "exit_motor_mode",
                                                                0xFE: "zero_position"}[d[7]]})
            r = _model_ranges(layout.models[k])
            p = (d[0] << 8) | d[1]
            v = (d[2] << 4) | (d[3] >> 4)
            kp = ((d[3] & 0xF) << 8) | d[4]
            kd = (d[5] << 4) | (d[6] >> 4)
            t = ((d[6] & 0xF) << 8) | d[7]
            return Decoded("motor_cmd", name, {"p": u2f(p, *r["position"], 16), "v": u2f(v, *r["velocity"], 12),
                                               "kp": u2f(kp, *r["kp"], 12), "kd": u2f(kd, *r["kd"], 12),
                                               "t": u2f(t, *r["torque"], 12)})
        if frame.can_id == layout.reply_id:
            if len(d) != 6:
                return bad("motor reply of %d bytes, not 6" % len(d))
            if d[0] not in layout.motor_ids:
                return bad("reply from unknown motor id %d" % d[0])
            k = layout.motor_ids.index(d[0])
            r = _model_ranges(layout.models[k])
            p = (d[1] << 8) | d[2]
            v = (d[3] << 4) | (d[4] >> 4)
            t = ((d[4] & 0xF) << 8) | d[5]
            return Decoded("motor_reply", "%s_%s" % (leg, LEG_JOINTS[k]),
                           {"p": u2f(p, *r["position"], 16), "v": u2f(v, *r["velocity"], 12),
                            "t": u2f(t, *r["torque"], 12)})
        return bad("unknown id 0x%03X on a leg bus" % frame.can_id)
    if bus == "arm":
        i = frame.can_id
        if i == 0x080:
            if len(d) != 2 or d[0] not in (1, 2, 3) or d[1] > 7:
                return bad("arm control frame malformed")
            return Decoded("arm_control", "node %d" % d[1] if d[1] else "all nodes",
                           {"command": {1: "enable", 2: "disable", 3: "clear_faults"}[d[0]]})
        if 0x101 <= i <= 0x106:
            if len(d) != 4 or d[3] > 1:
                return bad("arm torque command malformed")
            tq, = struct.unpack_from("<h", d, 0)
            return Decoded("arm_torque", "j2n6s300_joint_%d" % (i - 0x100),
                           {"torque": tq * 0.01, "counter": d[2], "drive": d[3]})
        if 0x181 <= i <= 0x186:
            if len(d) != 8:
                return bad("arm feedback of %d bytes, not 8" % len(d))
            p, v, t = struct.unpack("<ihh", d)
            return Decoded("arm_feedback", "j2n6s300_joint_%d" % (i - 0x180),
                           {"p": p * 1e-5, "v": v * 1e-3, "t": t * 0.01})
        if i in (0x1A1, 0x1A2):
            if len(d) != 8:
                return bad("F/T frame of %d bytes, not 8" % len(d))
            x, y, z = struct.unpack_from("<hhh", d, 0)
            s = 0.02 if i == 0x1A1 else 0.001
            return Decoded("ft_force" if i == 0x1A1 else "ft_torque", "wrist_ft",
                           {"x": x * s, "y": y * s, "z": z * s, "counter": d[6], "status": d[7]})
        if 0x701 <= i <= 0x707:
            if len(d) != 4 or d[0] > 3:
                return bad("status frame malformed")
            node = i - 0x700
            return Decoded("status", "wrist_ft" if node == 7 else "j2n6s300_joint_%d" % node,
                           {"state": ["boot", "disabled", "operational", "fault"][d[0]], "faults": "0x%02X" % d[1],
                            "temperature_c": struct.unpack("b", d[2:3])[0], "counter": d[3]})
        return bad("unknown id 0x%03X on the arm bus" % i)
    if bus == "imu":
        i = frame.can_id
        if i == 0x200:
            if len(d) != 8:
                return bad("IMU quaternion of %d bytes" % len(d))
            q = [c / 32000 for c in struct.unpack("<hhhh", d)]
            return Decoded("imu_quat", "imu", dict(zip("wxyz", q)))
        if i in (0x201, 0x202):
            if len(d) != 8:
                return bad("IMU vector of %d bytes" % len(d))
            x, y, z = struct.unpack_from("<hhh", d, 0)
            s = 1e-3 if i == 0x201 else 2e-3
            return Decoded("imu_gyro" if i == 0x201 else "imu_acc", "imu",
                           {"x": x * s, "y": y * s, "z": z * s, "counter": d[6], "status": d[7]})
        return bad("unknown id 0x%03X on the IMU bus" % i)
    return bad("no protocol")


_LOG_RE = re.compile(r"^\((?P<t>[0-9.]+)\)\s+(?P<if>\S+)\s+(?P<id>[0-9A-Fa-f]+)#(?P<data>R|[0-9A-Fa-f]*)")
_DEFAULT_RE = re.compile(r"^\s*(?:\((?P<t>[0-9.]+)\)\s+)?(?P<if>\S+)\s+(?P<id>[0-9A-Fa-f]+)\s+\[(?P<n>\d)\]\s*(?P<data>(?:[0-9A-Fa-f]{2}\s*)*)")


def parse_candump_line(line):
    """A `candump -L` line or a default-format candump line -> Frame (None if neither)."""
    m = _LOG_RE.match(line)
    if m:
        can_id = int(m["id"], 16)
        err = len(m["id"]) == 8 and bool(can_id & 0x20000000)
        rtr = m["data"] == "R"
        data = b"" if rtr else bytes.fromhex(m["data"])
        return Frame(m["if"], can_id & (0x1FFFFFFF if len(m["id"]) == 8 else 0x7FF), data, float(m["t"]), rtr, err)
    m = _DEFAULT_RE.match(line)
    if m:
        data = bytes.fromhex(m["data"].replace(" ", ""))
        return Frame(m["if"], int(m["id"], 16), data[: int(m["n"])], float(m["t"] or 0))
    return None


def read_candump(path):
    frames = []
    with open(path) as f:
        for line in f:
            fr = parse_candump_line(line)
            if fr is not None:
                frames.append(fr)
    return frames


def live(ifaces):
    socks = []
    for i in ifaces:
        s = socket.socket(socket.PF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
        s.bind((i,))
        socks.append((i, s))
    import select, time
    while True:
        ready, _, _ = select.select([s for _, s in socks], [], [])
        for i, s in socks:
            if s in ready:
                raw = s.recv(16)
                can_id, n = struct.unpack_from("<IB", raw)
                yield Frame(i, can_id & 0x1FFFFFFF if can_id & 0x80000000 else can_id & 0x7FF, raw[8:8 + n],
                            time.time(), bool(can_id & 0x40000000), bool(can_id & 0x20000000))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("log", nargs="?", help="candump log file ('-' for stdin)")
    ap.add_argument("--live", nargs="+", metavar="IFACE", help="decode live SocketCAN interfaces instead")
    ap.add_argument("--layout", default=str(DEFAULT_LAYOUT), help="bus layout (default: config/can_vcan.toml)")
    ap.add_argument("--bus", help="only this logical bus (leg_rf ... imu)")
    ap.add_argument("--summary", action="store_true", help="counts per bus and frame kind instead of frames")
    a = ap.parse_args(argv)
    if not a.log and not a.live:
        ap.error("give a candump log or --live IFACE...")
    layout = Layout(a.layout)
    if a.live:
        try:
            frames = live(a.live)
        except OSError as e:
            sys.exit("candecode: cannot open %s: %s" % (" ".join(a.live), e))
    elif a.log == "-":
        frames = (f for f in map(parse_candump_line, sys.stdin) if f)
    else:
        frames = read_candump(a.log)
    counts = {}
    bad = 0
    try:
        for fr in frames:
            bus = layout.bus_of_iface.get(fr.iface, fr.iface)
            if a.bus and bus != a.bus:
                continue
            d = decode(fr, layout)
            bad += not d.ok
            if a.summary:
                counts[(bus, d.kind if d.ok else "MALFORMED")] = counts.get((bus, d.kind if d.ok else "MALFORMED"), 0) + 1
            else:
                print("%17.6f %-6s %-6s %03X [%d] %-24s %s" % (fr.time, fr.iface, bus, fr.can_id, len(fr.data),
                                                              fr.data.hex(" "), d.text()), flush=bool(a.live))
    except (KeyboardInterrupt, BrokenPipeError):
        pass
    if a.summary:
        for (bus, kind), n in sorted(counts.items()):
            print("%-7s %-15s %8d" % (bus, kind, n))
        print("malformed: %d" % bad)
    return 0


if __name__ == "__main__":
    sys.exit(main())
