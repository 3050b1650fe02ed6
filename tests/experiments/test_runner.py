"""qmtools.experiments.runner: how a scenario becomes a launch file, without running it. The
derived launch and config copies are read back and checked against the scenario."""

import copy
import os
import tomllib
from pathlib import Path

import pytest

from qmtools.experiments import runner
from qmtools.toml_write import value as _toml_value

SOURCE = Path(os.environ.get("QM_SOURCE_DIR", Path(__file__).resolve().parents[2]))
BUILD = Path(os.environ.get("QM_BUILD_DIR", SOURCE / "build"))

runner.setup_paths(BUILD)


@pytest.fixture
def scenario():
    return copy.deepcopy(runner.load_scenario("ee_push")[1])


def derive(scn, mode, tmp_path):
    launch = runner.derive_run_launch(scn, mode, tmp_path)
    return tomllib.loads(Path(launch).read_text())


def args_of(launch, name):
    return [p for p in launch["process"] if p["name"] == name][0]["args"]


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
    wbc_cfg = Path(wbc[wbc.index("--config") + 1])
    adm_cfg = Path(wbc[wbc.index("--admittance") + 1])
    assert tomllib.loads(wbc_cfg.read_text())["wbc"]["mu"] == 0.45
    assert tomllib.loads(adm_cfg.read_text())["admittance"]["mu"] == 0.45
    hal = args_of(launch, "hal")
    assert float(hal[hal.index("--friction") + 1]) == 0.7
    # cI keeps the observer, so the commanded force of eq. (4) is in its log.
    assert "admittance" in [p["name"] for p in launch["process"]]


def test_arm_start_pose_reaches_the_hal_and_the_controllers(scenario, tmp_path):
    arm = [3.9, 2.8, 1.1, 4.1, 1.5, 1.3]
    scenario["target"]["arm_joint_positions"] = arm
    launch = derive(scenario, "ours", tmp_path)
    for name in ("admittance", "wbc"):
        a = args_of(launch, name)
        robot = tomllib.loads(Path(a[a.index("--robot") + 1]).read_text())
        assert robot["nominal"]["joint_positions"][12:] == arm
        shipped = tomllib.loads((SOURCE / "config" / "robot.toml").read_text())["nominal"]
        assert robot["nominal"]["joint_positions"][:12] == shipped["joint_positions"][:12]
        assert robot["nominal"]["base_position"] == shipped["base_position"]
    hal = args_of(launch, "hal")
    hal_cfg = tomllib.loads(Path(hal[hal.index("--config") + 1]).read_text())
    assert Path(hal_cfg["sim"]["scene"]).is_file(), "the copy's scene path still resolves"
    assert tomllib.loads(Path(hal_cfg["sim"]["robot_config"]).read_text())["nominal"]["joint_positions"][12:] == arm


def test_arm_start_pose_needs_six_angles(scenario, tmp_path):
    scenario["target"]["arm_joint_positions"] = [1.0, 2.0]
    with pytest.raises(SystemExit, match="6 angles"):
        derive(scenario, "ours", tmp_path)


def test_without_overrides_the_shipped_configs_are_used(scenario, tmp_path):
    shipped_mu = tomllib.loads((SOURCE / "config" / "wbc.toml").read_text())["wbc"]["mu"]
    scenario["scenario"]["controller_mu"] = shipped_mu
    scenario["target"].pop("arm_joint_positions", None)
    wbc = args_of(derive(scenario, "ours", tmp_path), "wbc")
    # The supervisor expands ${QM_SOURCE_DIR}; untouched arguments keep it.
    assert wbc[wbc.index("--robot") + 1] == "${QM_SOURCE_DIR}/config/robot.toml"
    assert wbc[wbc.index("--config") + 1] == "${QM_SOURCE_DIR}/config/wbc.toml"


def test_a_relative_run_folder_gives_paths_that_resolve_from_anywhere(scenario, tmp_path, monkeypatch):
    scenario["target"]["arm_joint_positions"] = [3.9, 2.8, 1.1, 4.1, 1.5, 1.3]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "rel" / "ours").mkdir(parents=True)
    launch = derive(scenario, "ours", Path("rel") / "ours")
    hal = args_of(launch, "hal")
    hal_cfg_path = Path(hal[hal.index("--config") + 1])
    assert hal_cfg_path.is_absolute()
    monkeypatch.chdir("/")
    robot_config = Path(tomllib.loads(hal_cfg_path.read_text())["sim"]["robot_config"])
    assert robot_config.is_absolute() and robot_config.is_file()


def test_the_default_state_is_the_estimator(scenario, tmp_path):
    scenario["scenario"].pop("state", None)
    assert "--truth" not in args_of(derive(scenario, "ours", tmp_path), "estimator")


def test_the_arm_array_is_found_in_its_section_across_lines_and_comments():
    text = ("[other]\njoint_positions = [9]\n[nominal]\nbase = [1]\njoint_positions = [\n"
            "  1, 2,  # a comment with [brackets] ]\n  3,\n]  # rad\nafter = 2\n")
    start, end = runner._array_span(text, "nominal", "joint_positions", "t")
    assert text[start:end] == "joint_positions = [\n  1, 2,  # a comment with [brackets] ]\n  3,\n]  # rad"
    with pytest.raises(SystemExit, match="not closed"):
        runner._array_span("[nominal]\njoint_positions = [1, 2\n", "nominal", "joint_positions", "t")
    with pytest.raises(SystemExit, match="no 'joint_positions"):
        runner._array_span("[nominal]\nx = 1\n[o]\njoint_positions = [1]\n", "nominal", "joint_positions", "t")


def test_config_values_are_replaced_once_and_written_as_toml_strings(tmp_path):
    text = "[sim]\nscene = \"../robots/scene.xml\"\n  robot_config = \"robot.toml\"  # start pose\n"
    path = tmp_path / 'odd \\dir "x"' / "robot.toml"
    out = runner._replace_key(text, "robot_config", _toml_value(str(path)), "t")
    assert tomllib.loads(out)["sim"] == {"scene": "../robots/scene.xml", "robot_config": str(path)}
    with pytest.raises(SystemExit, match="expected one 'floor_friction"):
        runner._replace_key(text, "floor_friction", "1.0", "t")


def test_a_section_header_may_carry_a_comment_and_keys_may_be_indented():
    text = "[nominal]  # the start pose\n  joint_positions = [1, 2]\n"
    start, end = runner._array_span(text, "nominal", "joint_positions", "t")
    assert text[start:end].strip() == "joint_positions = [1, 2]"


def test_a_key_is_replaced_only_in_its_section_keeping_its_comment():
    text = "[wbc]\nmu = 0.1   # the paper's\n[other]\nmu = 7\n"
    out = runner._replace_key(text, "mu", "0.3", "t", section="wbc")
    assert out == "[wbc]\nmu = 0.3   # the paper's\n[other]\nmu = 7\n"
    with pytest.raises(SystemExit, match=r"in \[absent\]|no \[absent\]"):
        runner._replace_key(text, "mu", "0.3", "t", section="absent")
