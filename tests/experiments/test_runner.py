"""qmtools.experiments.runner: how a scenario becomes a launch file, without running it. The
derived launch and its config overlays are read back (merged as the C++ processes merge them:
later files override earlier keys) and checked against the scenario."""

import copy
import math
import os
import tomllib
from pathlib import Path

import pytest

from qmtools import toml_write
from qmtools.config import files_of, load_layered, merge
from qmtools.experiments import runner

SOURCE = Path(os.environ.get("QM_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BUILD = Path(os.environ.get("QM_BUILD_DIR", SOURCE / "build"))

runner.setup_paths(BUILD)
SHIPPED = {name: tomllib.loads((SOURCE / "config" / name).read_text())
           for name in ("wbc.toml", "admittance.toml", "robot.toml", "hal_sim.toml")}


@pytest.fixture
def scenario():
    return copy.deepcopy(runner.load_scenario("ee_push")[1])


def derive(scn, mode, tmp_path):
    launch = runner.derive_run_launch(scn, mode, tmp_path)
    return tomllib.loads(Path(launch).read_text())


def args_of(launch, name):
    return [p for p in launch["process"] if p["name"] == name][0]["args"]


def merged(args, flag):
    """What a process reads for `flag`: every file given with it, later ones on top."""
    files = files_of(args, flag, SOURCE)
    assert files, "no %s in %s" % (flag, args)
    return load_layered(files)


def test_truth_state_gives_the_estimator_truth(scenario, tmp_path):
    scenario["scenario"]["state"] = "truth"
    assert "--truth" in args_of(derive(scenario, "ours", tmp_path), "estimator")
    scenario["scenario"]["state"] = "estimator"
    assert "--truth" not in args_of(derive(scenario, "ours", tmp_path), "estimator")


def test_unknown_state_is_refused_by_name(scenario, tmp_path):
    scenario["scenario"]["state"] = "oracle"
    with pytest.raises(SystemExit, match="oracle"):
        derive(scenario, "ours", tmp_path)


def test_controller_mu_reaches_both_controllers_and_the_hal_gets_the_floor(scenario, tmp_path):
    scenario["scenario"]["controller_mu"] = 0.45
    scenario["scenario"]["floor_friction"] = 0.7
    launch = derive(scenario, "ci", tmp_path)
    wbc = args_of(launch, "wbc")
    assert merged(wbc, "--config")["wbc"]["mu"] == 0.45
    assert merged(wbc, "--admittance")["admittance"]["mu"] == 0.45
    # The overlays change mu only: everything else is the shipped file's.
    assert merged(wbc, "--config") == merge(SHIPPED["wbc.toml"], {"wbc": {"mu": 0.45}})
    assert merged(wbc, "--admittance") == merge(SHIPPED["admittance.toml"], {"admittance": {"mu": 0.45}})
    # The shipped file comes first, the overlay after it (later files override earlier keys).
    assert files_of(wbc, "--config")[0] == str(SOURCE / "config" / "wbc.toml")
    assert tomllib.loads(Path(files_of(wbc, "--config")[-1]).read_text()) == {"wbc": {"mu": 0.45}}
    adm = args_of(launch, "admittance")
    assert merged(adm, "--config")["admittance"]["mu"] == 0.45
    hal = args_of(launch, "hal")
    assert float(hal[hal.index("--friction") + 1]) == 0.7
    # cI keeps the observer, so the commanded force of eq. (4) is in its log.
    assert "admittance" in [p["name"] for p in launch["process"]]


def test_arm_start_pose_reaches_the_hal_and_the_controllers(scenario, tmp_path):
    arm = [3.9, 2.8, 1.1, 4.1, 1.5, 1.3]
    scenario["target"]["arm_joint_positions"] = arm
    launch = derive(scenario, "ours", tmp_path)
    shipped = SHIPPED["robot.toml"]
    for name in ("admittance", "wbc", "hal"):
        a = args_of(launch, name)
        robot = merged(a, "--robot")
        assert robot["nominal"]["joint_positions"][12:] == arm, name
        assert robot["nominal"]["joint_positions"][:12] == shipped["nominal"]["joint_positions"][:12]
        # Everything but the six arm angles is the shipped robot.toml's.
        expected = merge(shipped, {"nominal": {"joint_positions": shipped["nominal"]["joint_positions"][:12] + arm}})
        assert robot == expected, name
        assert files_of(a, "--robot")[0] == str(SOURCE / "config" / "robot.toml"), name
    # The HAL's own config is the shipped one (and the experiments' lockstep wait): --robot
    # replaces its [sim] robot_config.
    hal = args_of(launch, "hal")
    assert files_of(hal, "--config", SOURCE)[0] == str(SOURCE / "config" / "hal_sim.toml")
    assert [Path(f).name for f in files_of(hal, "--config", SOURCE)[1:]] == ["hal_lockstep.toml"]
    # No copies of the shipped configs in the run folder, only overlays.
    assert not {"robot.toml", "hal_sim.toml", "wbc.toml", "admittance.toml"} & {p.name for p in tmp_path.iterdir()}


def test_arm_start_pose_needs_six_angles(scenario, tmp_path):
    scenario["target"]["arm_joint_positions"] = [1.0, 2.0]
    with pytest.raises(SystemExit, match="6 angles"):
        derive(scenario, "ours", tmp_path)
    scenario["target"]["arm_joint_positions"] = [1.0, 2.0, "three", 4.0, 5.0, 6.0]
    with pytest.raises(SystemExit, match="6 numbers"):
        derive(scenario, "ours", tmp_path)


def test_a_sensor_profile_overlays_the_hals_config(scenario, tmp_path):
    scenario["scenario"]["sensors"] = "datasheet"
    hal = merged(args_of(derive(scenario, "ours", tmp_path), "hal"), "--config")
    profile = tomllib.loads((SOURCE / "config" / "sensors" / "datasheet.toml").read_text())["sensors"]
    assert hal["sensors"] == profile
    assert hal["hal"] == SHIPPED["hal_sim.toml"]["hal"]  # on top of the shipped file, not instead
    scenario["scenario"]["sensors"] = "datasheet:imu"
    hal = merged(args_of(derive(scenario, "ours", tmp_path), "hal"), "--config")
    assert set(hal["sensors"]) == set(runner.SENSOR_GROUPS["imu"]) | {"description", "seed"}
    assert all(hal["sensors"][k] == profile[k] for k in runner.SENSOR_GROUPS["imu"])
    scenario["scenario"]["sensors"] = "perfect_sensors"
    with pytest.raises(SystemExit, match=r"perfect_sensors.*profiles: .*datasheet"):
        derive(scenario, "ours", tmp_path)
    scenario["scenario"]["sensors"] = "datasheet:eyes"
    with pytest.raises(SystemExit, match=r"no group 'eyes'.*imu"):
        derive(scenario, "ours", tmp_path)


def test_without_overrides_the_shipped_configs_are_used(scenario, tmp_path):
    shipped_mu = SHIPPED["wbc.toml"]["wbc"]["mu"]
    assert SHIPPED["admittance.toml"]["admittance"]["mu"] == shipped_mu
    scenario["scenario"]["controller_mu"] = shipped_mu
    scenario["target"].pop("arm_joint_positions", None)
    launch = derive(scenario, "ours", tmp_path)
    wbc = args_of(launch, "wbc")
    # The supervisor expands ${QM_SOURCE_DIR}; untouched arguments keep it.
    assert wbc[wbc.index("--robot") + 1] == "${QM_SOURCE_DIR}/config/robot.toml"
    assert wbc[wbc.index("--config") + 1] == "${QM_SOURCE_DIR}/config/wbc.toml"
    for name in ("wbc", "admittance"):
        a = args_of(launch, name)
        for flag in ("--config", "--robot", "--admittance"):
            assert a.count(flag) <= 1, "%s: no overlay expected, got %s" % (name, a)
    assert "--robot" not in args_of(launch, "hal")
    # The HAL's one overlay: an experiment waits for every command (runner.overlays).
    hal = args_of(launch, "hal")
    assert hal.count("--config") == 2, hal
    assert tomllib.loads(Path(files_of(hal, "--config")[-1]).read_text()) == {
        "lockstep": {"timeout_ms": runner.EXPERIMENT_LOCKSTEP_TIMEOUT_MS}}


def test_an_experiment_waits_longer_for_a_command_than_the_supervisor_for_a_heartbeat(scenario, tmp_path):
    hal = merged(args_of(derive(scenario, "ours", tmp_path), "hal"), "--config")
    assert hal["lockstep"]["timeout_ms"] == runner.EXPERIMENT_LOCKSTEP_TIMEOUT_MS
    assert hal["lockstep"]["startup_timeout_s"] == SHIPPED["hal_sim.toml"]["lockstep"]["startup_timeout_s"]
    for launch in sorted((SOURCE / "config" / "launch").glob("sim_*lockstep.toml")):
        heartbeat = tomllib.loads(launch.read_text())["run"]["heartbeat_timeout_ms"]
        assert runner.EXPERIMENT_LOCKSTEP_TIMEOUT_MS >= 2 * heartbeat, launch.name


def test_a_relative_run_folder_gives_paths_that_resolve_from_anywhere(scenario, tmp_path, monkeypatch):
    scenario["target"]["arm_joint_positions"] = [3.9, 2.8, 1.1, 4.1, 1.5, 1.3]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "rel" / "ours").mkdir(parents=True)
    launch = derive(scenario, "ours", Path("rel") / "ours")
    monkeypatch.chdir("/")
    for name in ("hal", "wbc", "admittance"):
        a = args_of(launch, name)
        for flag in ("--config", "--robot", "--admittance", "--disturbances"):
            for f in files_of(a, flag, SOURCE):
                assert Path(f).is_absolute() and Path(f).is_file(), (name, flag, f)
        assert merged(a, "--robot")["nominal"]["joint_positions"][12:] == [3.9, 2.8, 1.1, 4.1, 1.5, 1.3]


def test_the_default_state_is_the_estimator(scenario, tmp_path):
    scenario["scenario"].pop("state", None)
    assert "--truth" not in args_of(derive(scenario, "ours", tmp_path), "estimator")


def test_disturbances_are_written_as_the_scenario_has_them(scenario, tmp_path):
    launch = derive(scenario, "ours", tmp_path)
    hal = args_of(launch, "hal")
    written = tomllib.loads(Path(hal[hal.index("--disturbances") + 1]).read_text())
    assert written == {"disturbance": scenario["disturbance"]}


def test_layered_configs_merge_tables_and_replace_arrays(tmp_path):
    base = {"a": {"x": 1, "y": [1, 2, 3], "t": {"p": 1.0, "q": 2.0}}, "b": {"z": "s"}}
    over = {"a": {"y": [9], "t": {"q": 5.0}}, "c": {"n": True}}
    assert merge(base, over) == {"a": {"x": 1, "y": [9], "t": {"p": 1.0, "q": 5.0}}, "b": {"z": "s"},
                                 "c": {"n": True}}
    assert base["a"]["t"] == {"p": 1.0, "q": 2.0}, "merge leaves its inputs alone"
    p1 = toml_write.write(base, tmp_path / "1.toml")
    p2 = toml_write.write(over, tmp_path / "2.toml")
    assert load_layered([p1, p2]) == merge(base, over)
    assert files_of(["--config", "a", "--x", "--config", "b", "--config"], "--config", SOURCE) == ["a", "b"]


def test_toml_write_round_trips_what_the_tools_write(tmp_path):
    path = str(tmp_path / 'odd \\dir "x" ü\t' / "robot.toml")
    doc = {"run": {"description": "a \"quoted\" name", "ordered_start": True, "n": 3},
           "sim": {"robot_config": path, "kd": [4.0, 0.1, -2.5e-7], "nested": [[1, 2], [3]]},
           "process": [{"name": "hal", "args": ["--config", path]}, {"name": "wbc", "args": []}],
           "inf": {"v": math.inf}}
    text = toml_write.dumps(doc)
    assert tomllib.loads(text) == doc
    assert toml_write.dumps({"admittance": {"mu": 0.3}}) == "[admittance]\nmu = 0.3\n"
    assert tomllib.loads("v = " + toml_write.value(path))["v"] == path
    with pytest.raises(TypeError):
        toml_write.value(object())


def test_commands_add_the_operator_before_the_hal_with_the_schedule(tmp_path):
    scn = copy.deepcopy(runner.load_scenario("trot_forward")[1])
    launch = derive(scn, "ours", tmp_path)
    names = [p["name"] for p in launch["process"]]
    assert names.index("operator") == names.index("hal") - 1, names
    args = args_of(launch, "operator")
    schedule = tomllib.loads(Path(args[args.index("--schedule") + 1]).read_text())
    assert schedule["command"] == scn["command"]
    # No [[disturbance]]: the HAL gets no disturbance file.
    assert "--disturbances" not in args_of(launch, "hal")


def test_the_operator_sends_the_hand_target_of_the_scenarios_arm_pose(tmp_path):
    # qm_operator's OPERATOR_CMD carries the hand's target from its --robot's nominal pose: with
    # the shipped one a gait command moved the target of a drawn arm pose 0.2 m away (found
    # trotting with the arm high, docs/experiments.md finding 10).
    scn = copy.deepcopy(runner.load_scenario("trot_forward")[1])
    arm = [3.9, 2.8, 1.1, 4.1, 1.5, 1.3]
    scn.setdefault("target", {})["arm_joint_positions"] = arm
    for layout in runner.LAYOUTS:
        run_dir = tmp_path / layout
        run_dir.mkdir()
        launch = tomllib.loads(Path(runner.derive_run_launch(scn, "ours", run_dir, layout=layout)).read_text())
        robot = merged(args_of(launch, "operator"), "--robot")
        assert robot["nominal"]["joint_positions"][12:] == arm, layout


def test_a_scenario_with_neither_push_nor_command_is_refused(tmp_path):
    p = tmp_path / "idle.toml"
    p.write_text('[scenario]\nduration = 1.0\nmodes = ["ours"]\nfloor_friction = 1.0\ncontroller_mu = 0.3\n'
                 'response = "trunk"\n')
    with pytest.raises(SystemExit, match="nothing happens"):
        runner.load_scenario(str(p))
