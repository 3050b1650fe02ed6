"""`qm spy --gui`: Debian's lcm-spy with the jar of qm's types (CMake target qm_lcmtypes_java),
started as `qm spy --gui` starts it (qmtools.spy_gui.command), under Xvfb, against a running stack
(sim_stand_realtime: ROBOT_STATE, JOINT_CMD, SIM_TRUTH, HEARTBEAT). A probe in the same JVM
(SpyProbe.java) reads lcm-spy's channel table and takes a screenshot: the table must list qm's
channels with their decoded types, and the screenshot must not be blank."""

import os
import shutil
import signal
import subprocess
from pathlib import Path

import pytest

from qmtools import spy_gui
from qmtools.stack import Run, derive_launch, latest_heartbeat
from tools_harness import BUILD_DIR, lcm_url, wait_for

PORT = 7980  # 7980-7984
HERE = Path(__file__).parent
CHANNELS = ["ROBOT_STATE", "JOINT_CMD", "SIM_TRUTH", "HEARTBEAT"]


@pytest.fixture
def display():
    xvfb = shutil.which("Xvfb")
    if not xvfb:
        pytest.fail("Xvfb is not installed (package xvfb, tools/setup/debian-packages.txt)")
    r, w = os.pipe()
    p = subprocess.Popen([xvfb, "-displayfd", str(w), "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
                         pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(w)
    try:
        with os.fdopen(r) as f:
            number = f.readline().strip()  # Xvfb writes its display number once it accepts clients
        assert number.isdigit(), "Xvfb did not start"
        yield ":" + number
    finally:
        p.terminate()
        p.wait(30)


def test_lcm_spy_lists_and_decodes_qm_channels(tmp_path, display):
    probe_dir = tmp_path / "probe"
    probe_dir.mkdir()
    javac = subprocess.run(["javac", "-cp", spy_gui.SYSTEM_JARS[0], "-d", str(probe_dir), str(HERE / "SpyProbe.java")],
                           capture_output=True, text=True)
    assert javac.returncode == 0, javac.stderr
    launch = derive_launch("sim_stand_realtime", tmp_path, {"hal": ["--duration", "120"]})
    run = Run(launch, tmp_path / "run.lcmlog", PORT, supervisor_args=("--quiet",))
    shot = tmp_path / "lcm-spy.png"
    try:
        def up():
            assert run.proc.poll() is None, "the stack ended: %s" % run.proc.communicate()[1][-2000:]
            return latest_heartbeat(run.log_path, "hal")
        wait_for(up, 120, "the HAL's first heartbeat", poll=0.5)
        cmd = spy_gui.command(BUILD_DIR, lcm_url(PORT), main_class="SpyProbe", extra_classpath=[str(probe_dir)])
        cmd[1:1] = ["-Dprobe.out=%s" % shot, "-Dprobe.wait_ms=90000", "-Dprobe.channels=" + ",".join(CHANNELS)]
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=240, env=dict(os.environ, DISPLAY=display))
    finally:
        run.proc.send_signal(signal.SIGINT)
        run.wait()
    rows = [l[4:] for l in p.stdout.splitlines() if l.startswith("ROW ")]
    print("\n".join(rows))
    keep = BUILD_DIR / "Testing" / "lcm-spy.png"  # for a person to look at
    if shot.exists():
        keep.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(shot, keep)
    assert p.returncode == 0, "lcm-spy's table does not show every channel decoded:\n%s\n%s" % (
        "\n".join(rows), p.stderr[-2000:])
    types = {r.split("|")[0]: r.split("|")[1] for r in rows}
    assert types["ROBOT_STATE"] == "robot_state_t" and types["JOINT_CMD"] == "joint_command_t"
    assert types["HEARTBEAT"] == "heartbeat_t" and types["SIM_TRUTH"] == "sim_truth_t"
    # The screenshot: the window drawn (not one colour); lcm-spy's table is mostly white on grey.
    from matplotlib import image
    img = image.imread(str(shot))
    assert img.shape[0] == 800 and img.shape[1] == 1280
    assert img[..., :3].std() > 0.05, "the screenshot is blank"
