"""The paper's experiments (config/scenarios/ee_push, ee_push_short, trunk_push_stance and
trunk_push_stance_short) and issue 16's ee_push_y and ee_push_arm_limit, run by the real experiment command (qmtools/experiments/experiment.py,
what `./qm experiment <name>` calls), for both modes, in lockstep under the supervisor. Asserts
that each run is reported completely and, for mode ours, issue 6's acceptance; cI is reported,
never judged."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

SOURCE = Path(os.environ.get("QM_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BUILD = Path(os.environ.get("QM_BUILD_DIR", SOURCE / "build"))
TOOL = "qmtools.experiments.experiment"  # python -m, as `./qm experiment` runs it
PORTS = {"ee_push": 7880, "ee_push_short": 7882, "trunk_push_stance": 7884,
         "trunk_push_stance_short": 7886, "ee_push_y": 7888, "ee_push_arm_limit": 7890}  # +1 per mode

# What fails for ours, measured (docs/experiments.md, "Findings"): the criteria that fail, exactly.
# The test asserts this set, so a regression elsewhere (a fall, a torque over its limit) still
# fails it, and so does ours passing one of these (then update this table and the docs).
EXPECTED_FAILURES = {
    # The paper's mu = 0.1 with a 0.25 s push: ours stands and returns without overshoot (cI
    # falls), but the paper's overdamped trunk proxy (Do 700, Ko 500, Mo 27.37: slow pole 0.73 1/s) takes
    # ~6.6 s to settle into the 2 % band, not 3 s.
    "trunk_push_stance_short": {"settling_time_s"},
    # 100 N on the hand for 0.25 s is beyond the stance's tipping bound (69.5 N for a forward push
    # on the hand, qmtools.experiments.evaluate.push_bounds): the hind feet leave the ground within
    # 30 ms in every variant measured, and the robot rides it out or not on a small margin. With
    # the wrist in the trunk's tau_f (shipped) it falls 0.83 s after the release; with "gravity"
    # it stood (docs/experiments.md, finding 9). Finding 11 traces the fall: the trunk yields at its
    # friction bound and is carried 0.3 m over its front feet, whose hip torques saturate. The arm's
    # torque passes its limit at 4.266 s, after the fall (4.079 s), in the HAL's damping, as the
    # fallen robot lies on its arm.
    "ee_push_short": {"no_fall", "settling_time_s", "arm_torques_within_limits"},
}
# How a run of ours may end other than "ok" (the fall above ends it in the WBC's damping).
EXPECTED_OUTCOME = {"ee_push_short": "degraded"}


@pytest.fixture(scope="module", params=sorted(PORTS))
def experiment(request, tmp_path_factory):
    name = request.param
    out = tmp_path_factory.mktemp(name)
    r = subprocess.run([sys.executable, "-m", TOOL, name, "--build-dir", str(BUILD), "--out", str(out),
                        "--port", str(PORTS[name])], capture_output=True, text=True, timeout=800)
    print(r.stdout[-6000:])
    return name, out, r


def test_both_modes_run_and_are_reported(experiment):
    name, out, r = experiment
    assert r.returncode == 0, r.stderr[-4000:]
    result = json.loads((out / "metrics.json").read_text())
    assert set(result["metrics"]) == {"ours", "ci"}
    for mode, m in result["metrics"].items():
        assert (out / mode / "run.lcmlog").stat().st_size > 0, "each run keeps its log"
        # Lockstep timeouts (the HAL waited 100 ms for a command) are reported in the table, not
        # asserted: a fallen robot's QP is slow and a loaded machine can add the rest.
        # Ours must end its run cleanly. The baseline may fall or blow up the physics (cI in
        # ee_push_short diverges at about 6.6 s): an outcome, reported, with its metrics up to there.
        outcome = m["timing"]["outcome"]
        if mode == "ours":
            assert outcome.split(":")[0] == EXPECTED_OUTCOME.get(name, "ok"), (mode, outcome)
        else:
            assert outcome != "failed", (mode, outcome)
        for key in ("peak_deviation_m", "overshoot_pct", "band_exits", "band_crossings", "settling_time_s",
                    "max_foot_slip_m", "fell", "max_ground_fx_over_fz", "arm_joints"):
            assert key in m, "%s: %s has no %s" % (name, mode, key)
        assert len(m["arm_joints"]) == 6
        assert m["peak_deviation_m"] > 10 * max(m["pre_push_offset_m"] or 0.0, 1e-5), "the push moved the robot"
    assert result["metrics"]["ours"]["max_proxy_separation_arm_rad"] is not None
    # The report lists the gains the runs used: the paper's impedance along x in both modes, and
    # the scenario's friction coefficient in the WBC and the admittance (the config copies).
    gains = result["gains"]
    assert gains["impedance K_d (x, y, z, rx, ry, rz)"][0] == 2000.0
    assert gains["impedance D_d (x, y, z, rx, ry, rz)"][0] == 20.0
    mu = result["settings"]["scenario"]["controller_mu"]
    assert gains["WBC mu (friction pyramids)"] == mu and gains["admittance mu (trunk x, y bounds)"] == mu
    table = (out / "table.md").read_text()
    assert "| metric | ours | cI |" in table and "Acceptance" in table and "| arm Do (ours only) |" in table
    for png in ("response.png", "arm_joints.png", "trunk_force.png"):
        assert (out / png).stat().st_size > 10000, png
    if (BUILD / "bin" / "qm_render").exists():
        for mode in ("ours", "ci"):
            for moment in ("before", "peak", "after"):
                assert (out / ("render_%s_%s.png" % (mode, moment))).stat().st_size > 10000


def test_ee_push_short_still_commands_beyond_the_arm_limit(experiment):
    """The scenario exists to exercise Fig. 5's saturation: the commanded torque of eq. (4) at
    joint 2 must exceed the 20 N m limit (measured: 35 N m), or it tests nothing."""
    name, out, r = experiment
    if name != "ee_push_short":
        pytest.skip("only ee_push_short is about arm saturation")
    joint2 = json.loads((out / "metrics.json").read_text())["metrics"]["ours"]["arm_joints"][1]
    assert joint2["max_commanded_tau_d_Nm"] > joint2["limit_Nm"], joint2


def test_the_arm_proxy_saturates_when_its_applied_torque_is_at_the_limit(experiment):
    """Issue 16, item 1: with the arm's bound on the applied torque (bounds.arm_limit_on), the
    proxy of a joint at its limit says saturated. Measured on ee_push_arm_limit's joint 2: 344
    ticks saturated, 323 at the limit, 2 at the limit without the flag, 23 flagged below it (the
    one-tick-old estimate of the rest of the torque, at onset and release). On the tracking force
    alone the flag was never set (0 of 242)."""
    name, out, r = experiment
    if name != "ee_push_arm_limit":
        pytest.skip("only ee_push_arm_limit reaches the arm's limit")
    j2 = json.loads((out / "metrics.json").read_text())["metrics"]["ours"]["arm_joints"][1]
    assert j2["at_limit_ticks"] > 100, j2  # the scenario must reach the limit, or it tests nothing
    assert j2["at_limit_but_not_saturated_ticks"] < 0.1 * j2["at_limit_ticks"], j2
    assert j2["saturated_but_not_at_limit_ticks"] < 0.1 * j2["at_limit_ticks"], j2


def test_ours_meets_the_acceptance(experiment):
    name, out, r = experiment
    assert r.returncode == 0, r.stderr[-4000:]
    acc = json.loads((out / "metrics.json").read_text())["acceptance_ours"]
    failed = {k for k, v in acc.items() if not v["pass"]}
    report = "; ".join("%s = %s (bound %s)" % (k, acc[k]["value"], acc[k]["bound"]) for k in sorted(failed))
    # No fall; arm torques within limits at every tick; after release overshoot <= 5 % of the
    # peak, at most one exit from the +-2 % band, settled within 3 s. Where a criterion is known
    # to fail (EXPECTED_FAILURES), exactly those fail.
    expected = EXPECTED_FAILURES.get(name, set())
    assert failed == expected, "%s, mode ours: failed {%s}, expected {%s}: %s" % (
        name, ", ".join(sorted(failed)), ", ".join(sorted(expected)), report)
