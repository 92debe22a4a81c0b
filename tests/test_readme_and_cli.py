"""The README's quick start runs; the command line answers --help and runs the demo."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from shield.cli.main import main

ROOT = Path(__file__).resolve().parents[1]


def test_readme_python_blocks_run(capsys):
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "the README has no python quick start"
    for number, block in enumerate(blocks):
        exec(compile(block, f"README python block {number}", "exec"), {})
    out = capsys.readouterr().out
    assert "FilterStatus" in out and "Mode." in out and "False" in out  # no collision


def test_readme_commands_match_ci():
    text = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    test_command = [
        line for line in re.findall(r"```bash\n(.*?)\n```", text, flags=re.S) if "pytest" in line
    ]
    assert len(test_command) == 1
    assert test_command[0] in ci.splitlines()


@pytest.mark.parametrize(
    "argv",
    [
        ["--help"],
        ["demo", "--help"],
        ["eval", "--help"],
        ["campaign", "--help"],
        ["verify", "--help"],
    ],
)
def test_every_command_has_help(argv, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 0
    assert "usage: shield" in capsys.readouterr().out


def test_the_highway_demo_runs_the_shipped_dqn_raw_and_shielded(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "shield", "demo", "--episodes", "1", "--workers", "1",
         "--out", str(tmp_path / "demo")],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "COLUMNS": "120"},
    ).stdout  # fmt: skip
    assert "raw" in out and "shielded" in out and "collision_rate" in out
    html = (tmp_path / "demo" / "report.html").read_text()
    assert "highway-dqn" in html and html.count("data:image/png;base64,") >= 3


def test_the_acc_demo_runs_and_reports_both_runs(tmp_path):
    png = tmp_path / "demo.png"
    out = subprocess.run(
        [sys.executable, "-m", "shield", "demo", "--acc", "--duration", "12", "--plot", str(png)],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "COLUMNS": "120"},
    ).stdout
    assert "no filter" in out and "CBF-QP filter" in out
    assert "collision (gap z <= 0)" in out
    assert png.stat().st_size > 10_000


def test_bad_demo_arguments_are_refused(capsys):
    assert main(["demo", "--acc", "--dt", "-1"]) == 2
    assert "must be positive" in capsys.readouterr().err


@pytest.mark.parametrize("script", ["acc.py", "unicycle.py"])
def test_examples_save_their_plot(script, tmp_path):
    png = tmp_path / "out.png"
    subprocess.run(
        [sys.executable, str(ROOT / "examples" / script), "--out", str(png), "--duration", "6"],
        capture_output=True,
        text=True,
        check=True,
        cwd=tmp_path,
    )
    assert png.stat().st_size > 10_000


def test_the_readme_shield_example_hands_control_back_to_the_policy(monkeypatch, capsys):
    """The "Shield a policy" block, run unchanged to its end: the policy drives again after any
    hand-over to the safety controller, and the point keeps moving (it never rests forever)."""
    from shield.runtime.meta_controller import Mode, SwitchEvent
    from shield.runtime.wrapper import ShieldWrapper

    text = (ROOT / "README.md").read_text()
    block = re.search(r"## Shield a policy\n.*?```python\n(.*?)```", text, flags=re.S)
    assert block, "the README has no 'Shield a policy' python block"
    decisions, positions, infos = [], [], []
    step = ShieldWrapper.step

    def recorded_step(self, action):
        observation, reward, terminated, truncated, info = step(self, action)
        decisions.append(info["shield"])
        positions.append(observation.copy())
        infos.append(info)
        return observation, reward, terminated, truncated, info

    monkeypatch.setattr(ShieldWrapper, "step", recorded_step)
    exec(compile(block.group(1), "README 'Shield a policy'", "exec"), {})
    capsys.readouterr()
    assert len(decisions) >= 30 and not any(d.fault for d in decisions)
    handovers = [t for t, d in enumerate(decisions) if d.event is SwitchEvent.FSC]
    for t in handovers:  # every hand-over is followed by the policy driving again
        assert any(d.mode is Mode.AC for d in decisions[t + 1 :]), f"stuck in SC from step {t}"
    assert decisions[-1].mode is Mode.AC
    travelled = np.linalg.norm(positions[-1] - positions[-10])
    assert travelled > 0.1, f"the point moved {travelled:.3g} m in its last 10 steps"
    assert infos[-1]["success"] and not any(info["collision"] for info in infos)  # at its goal
