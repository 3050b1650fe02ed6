"""Trotting in place through the real processes (issue: trot): qm_operator -> qm_controller
(estimator, admittance, WBC mode ours, composed) -> qm_hal (sim, lockstep) under the supervisor,
the estimator's state in the loop, judged on SIM_TRUTH and WBC_DEBUG."""

import math

from qmtools.experiments import runner
from qmtools.stack import Log

PORT = 7861
TROT_AT, STAND_AT, END = 0.5, 4.5, 5.0


def scenario():
    return {"scenario": {"description": "trot in place, short", "duration": END, "modes": ["ours"],
                         "floor_friction": 1.0, "controller_mu": 0.3, "state": "estimator", "response": "trunk"},
            "command": [{"t": TROT_AT, "gait": "trot", "period": 0.5, "duty": 0.6},
                        {"t": STAND_AT, "gait": "stand"}]}


def test_trots_in_place_and_stays_up(tmp_path):
    r = runner.run(scenario(), "ours", tmp_path, PORT)
    assert r["returncode"] == 0, r["stderr_tail"]
    log = Log(r["log"])
    truth = log.channel("SIM_TRUTH")
    dbg = {d.seq: d for d in log.channel("WBC_DEBUG")}
    assert len(truth) == int(END * 1000) + 1
    # It stepped: between the trot's start and the stand, each foot went through its swings
    # (0.2 s every 0.5 s: 8 in 4 s), and the simulator saw the foot off the ground mid-swing.
    for f in range(4):
        contact = [dbg[t.seq].contact[f] for t in truth if TROT_AT <= t.utime * 1e-6 < STAND_AT]
        lift_offs = sum(1 for a, b in zip(contact, contact[1:]) if a == 1 and b == 0)
        assert lift_offs == 8, (f, lift_offs)
        airborne = [t.foot_contact[f] == 0 for t in truth
                    if dbg[t.seq].contact[f] == 0 and 0.3 < dbg[t.seq].gait_phase % 0.5 / 0.5 < 0.7]
        assert airborne and sum(airborne) / len(airborne) > 0.9, f
    # It stayed up, level and in place (the acceptance of trot_in_place, on a shorter run).
    z0 = truth[0].base_position[2]
    for t in truth:
        w, x, y, z = t.base_orientation_wxyz
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, 1 - 2 * (x * x + y * y)))))
        assert tilt < 5.0, (t.utime, tilt)
        assert abs(t.base_position[2] - z0) < 0.02, (t.utime, t.base_position)
        assert math.hypot(t.base_position[0], t.base_position[1]) < 0.05, (t.utime, t.base_position)
    # All four feet back down and standing at the end; no QP failed.
    assert all(c == 1 for c in dbg[truth[-1].seq].contact)
    assert all(d.consecutive_failures == 0 for d in dbg.values())
    # From the first command on, the stance set comes from the shared schedule in every process:
    # the estimator's matches the WBC's on every tick (before it, the estimator uses foot forces).
    base = {b.seq: b for b in log.channel("BASE_STATE")}
    mismatched = sum(1 for s, d in dbg.items()
                     if s in base and d.utime >= TROT_AT * 1e6 and list(base[s].contact) != list(d.contact))
    assert mismatched == 0
