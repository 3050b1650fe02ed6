"""qm evaluate (qmtools/experiments/evaluate.py): the draw is fixed by its seed, a push is judged
along its own direction, and a short draw runs through the real stack for mode ours with the
scenarios' acceptance."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

SOURCE = Path(os.environ.get("QM_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BUILD = Path(os.environ.get("QM_BUILD_DIR", SOURCE / "build"))
from qmtools.experiments import evaluate

PORT = 7934  # 7934-7935


def test_the_draw_is_fixed_by_its_seed_and_covers_both_bodies():
    a, b = evaluate.draw_cases(10, 2024), evaluate.draw_cases(10, 2024)
    assert a == b
    assert a != evaluate.draw_cases(10, 2025)
    assert {c["body"] for c in a} == {"ee", "trunk"}
    for c in a:
        assert 10 <= c["force_N"] <= 60 and 0.1 <= c["duration_s"] <= 2.0 and 2.5 <= c["start_s"] <= 4.0
        assert c["body"] == "ee" or c["elevation_deg"] == 0.0


def test_a_case_pushes_and_is_judged_along_its_own_direction():
    c = evaluate.draw_cases(2, 2024)[1]
    scn = evaluate.scenario_for(c)
    d = scn["scenario"]["direction"]
    assert abs(math.hypot(*d) - 1) < 1e-12
    f = scn["disturbance"][0]["force"]
    assert all(abs(fi - c["force_N"] * di) < 1e-9 for fi, di in zip(f, d))
    assert scn["scenario"]["duration"] == round(c["start_s"] + c["duration_s"] + 5.0, 3)


def test_a_short_draw_runs_and_ours_meets_the_acceptance(tmp_path):
    r = subprocess.run([sys.executable, "-m", "qmtools.experiments.evaluate", "--cases", "2", "--modes", "ours",
                        "--build-dir", str(BUILD), "--out", str(tmp_path), "--port", str(PORT), "--keep-logs"],
                       capture_output=True, text=True, timeout=600)
    print(r.stdout[-4000:])
    assert r.returncode == 0, r.stderr[-4000:]
    result = json.loads((tmp_path / "evaluate.json").read_text())
    assert [run["case"]["body"] for run in result["runs"]] == ["ee", "trunk"]
    for run in result["runs"]:
        m = run["metrics"]
        # Along its own direction the push moves the robot (a trunk push of 23 N: 0.3 mm), far
        # more than the offset before it; judged along a wrong axis it would barely show.
        assert m["peak_deviation_m"] > 10 * max(m["pre_push_offset_m"] or 0.0, 1e-5), m["peak_deviation_m"]
        failed = [k for k, v in run["acceptance"].items() if not v["pass"]]
        assert not failed, (run["case"], failed)
    assert "| every criterion | 2 |" in (tmp_path / "evaluate.md").read_text()

    # Case 2 pushes the trunk at azimuth 258 deg, mostly along -y: judged along its direction, its
    # peak is the trunk's largest excursion that way; along x (the scenarios' axis) it is a fifth.
    from qmtools.experiments import metrics
    trunk = result["runs"][1]
    S = metrics.load_series(tmp_path / "runs" / "case02_ours" / "run.lcmlog")
    d = trunk["case"]["azimuth_deg"]
    along = S["base_pos"][:, :2] @ [math.cos(math.radians(d)), math.sin(math.radians(d))]
    peak = trunk["metrics"]["peak_deviation_m"]
    assert abs(peak) <= abs(along - along[0]).max() + 1e-6
    x = S["base_pos"][:, 0]
    assert abs(x - x[0]).max() < 0.5 * abs(peak), "the x excursion of a push mostly along -y"
