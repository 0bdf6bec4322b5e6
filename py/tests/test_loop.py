"""The loop a user runs on their own robot, end to end, at a small size.

gatewayd with demo peers on a one-DOF schema (three channels cut from the
simulator) records MCAP -> ``tactile train --trace <recording> --side robot
--export models/mine`` -> ``gatewayd --check-config`` accepts the bundle -> a
gatewayd that was already running picks it up on SIGHUP and its stats show
it serving. Real processes throughout: the debug gatewayd and peer binaries
that ``cargo test`` builds, iceoryx2 between them, the wheel's Rust core.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest

from tactile.cli import main

pytest.importorskip("torch")

CHANNELS_X = ("p_x", "v_x", "f_x")


def _binaries(repo_root: Path) -> Path:
    """The directory with gatewayd and peer, built if missing."""
    target = Path(os.environ.get("CARGO_TARGET_DIR", repo_root / "target")) / "debug"
    if not (target / "gatewayd").is_file() or not (target / "peer").is_file():
        build = subprocess.run(["cargo", "build", "--locked", "-p", "tactile-gatewayd", "--bins"],
                               cwd=repo_root, capture_output=True, text=True)
        if build.returncode != 0:
            message = f"cannot build gatewayd: {build.stderr[-2000:]}"
            if os.environ.get("CI") == "true":
                pytest.fail(message)
            pytest.skip(message)
    return target


def _config(dir: Path, name: str) -> Path:
    """A gateway config: both sides one-DOF, the robot's chain led by models/mine."""
    side = """
[{side}]
schema = "one-dof"
[{side}.predictor]
kind = "chain"
variance-bound = 1.0
{first}
[[{side}.predictor.members]]
kind = "zoh"
[{side}.safety]
max-predictions = 50
recover-samples = 20
variance-limit = 10.0
force-ramp-ms = 200
release-ramp-ms = 20
position-limit = 3.0
velocity-limit = 20.0
force-limit = 40.0
position-step = 0.05
velocity-step = 2.5
force-step = 4.0
"""
    onnx = '[[robot.predictor.members]]\nkind = "onnx"\nbundle = "models/mine"\noptional = true\n'
    text = f"""
[gateway]
node-name = "{name}-gw"
sample-period-us = 1000
deadline-slack-us = 1500
stream-timeout-ms = 500

[services]
operator-in = "{name}/operator/in"
operator-out = "{name}/operator/out"
robot-in = "{name}/robot/in"
robot-out = "{name}/robot/out"
stats = "{name}/stats"
{side.format(side="operator", first="")}
{side.format(side="robot", first=onnx)}
[recording]
enabled = true
directory = "recordings"
flush-interval-ms = 200

[metrics]
stats-interval-ms = 500
log-interval-s = 1

[demo]
duration-s = 6
trace = "sim"
seed = 3
loss = 0.05
burst-start = 0.002
burst-length = 20
delay-us = 100
jitter-us = 1200
"""
    path = dir / "edge.toml"
    path.write_text(text)
    return path


class _Lines:
    """A child's stdout, read on a thread, so the test can wait for a line."""

    def __init__(self, proc: subprocess.Popen):
        self.lines: list[str] = []
        self._thread = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self._thread.start()

    def _read(self, proc: subprocess.Popen) -> None:
        assert proc.stdout is not None
        try:
            for line in proc.stdout:
                self.lines.append(line)
        except ValueError:  # the test closed the pipe: the child is gone
            pass

    def wait_for(self, pattern: str, timeout: float, since: int = 0) -> re.Match:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for line in self.lines[since:]:
                if m := re.search(pattern, line):
                    return m
            time.sleep(0.1)
        raise AssertionError(f"no line matching {pattern!r} in {timeout} s; got:\n" + "".join(self.lines[-20:]))


def test_record_train_check_and_reload_on_a_one_dof_robot(tmp_path, repo_root):
    bins = _binaries(repo_root)
    gatewayd = str(bins / "gatewayd")
    config = _config(tmp_path, f"loop{os.getpid()}")

    # 1. A session on the one-DOF schema, recorded. The demo peers send the
    #    configured three channels: nothing is rejected.
    demo = subprocess.run([gatewayd, "--config", str(config), "--demo"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert demo.returncode == 0, demo.stderr[-3000:]
    assert "malformed 0" in demo.stdout, demo.stdout
    recordings = sorted((tmp_path / "recordings").glob("*.mcap"))
    assert len(recordings) == 1

    # 2. A gatewayd that keeps running, its robot chain without a bundle yet.
    log = tmp_path / "live.log"
    with log.open("w") as err:
        live = subprocess.Popen([gatewayd, "--config", str(config), "--demo", "--demo-duration", "300"],
                                cwd=tmp_path, stdout=subprocess.PIPE, stderr=err, text=True,
                                start_new_session=True)
        try:
            _train_check_and_reload(live, gatewayd, config, recordings[0], tmp_path)
        finally:
            if live.poll() is None:
                os.killpg(live.pid, signal.SIGTERM)
            try:
                live.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(live.pid, signal.SIGKILL)
                live.wait()
            assert live.stdout is not None
            live.stdout.close()
    assert live.returncode == 0, log.read_text()[-3000:]
    assert "predictor reloaded" in log.read_text()


def _train_check_and_reload(live: subprocess.Popen, gatewayd: str, config: Path, recording: Path,
                            tmp_path: Path) -> None:
    out = _Lines(live)
    out.wait_for(r"robot: rx [1-9].*\| zoh$", timeout=60)

    # 3. Train on the recording's robot input and export the bundle.
    rc = main(["train", "--trace", str(recording), "--side", "robot", "--arch", "fc",
               "--method", "gp-nn", "--epochs", "2", "--max-windows", "400", "--optimizer", "adam",
               "--out", str(tmp_path / "run"), "--export", str(tmp_path / "models" / "mine")])
    assert rc == 0
    bundle = json.loads((tmp_path / "models" / "mine" / "bundle.json").read_text())
    assert [c["name"] for c in bundle["schema"]["channels"]] == list(CHANNELS_X)
    assert bundle["sample_rate_hz"] == 1000

    # 4. The config check builds the chain as a start would: the bundle leads.
    check = subprocess.run([gatewayd, "--config", str(config), "--check-config"], cwd=tmp_path,
                           capture_output=True, text=True, timeout=120)
    assert check.returncode == 0, check.stderr
    assert "robot -> operator with fc" in check.stdout, check.stdout

    # 5. SIGHUP: the running gateway reloads and its stats show the bundle serving.
    mark = len(out.lines)
    os.kill(live.pid, signal.SIGHUP)
    out.wait_for(r"robot: rx .*\| fc$", timeout=60, since=mark)
