"""What a new user hits, tried as one would: every misuse is one line on stderr and exit code 2
(never a traceback), a policy that faults at every step fails the run (exit 1) and says why,
and a policy of another environment is refused at its first step."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from _blocked_imports import python_without, worktree_env

from shield.cli.main import main

ENV = "barrier_shield/IntegratorObstacles-v0"
SHORT = ["--episodes", "1", "--max-steps", "4"]


def boom(observation):
    """A policy that raises at every step."""
    raise RuntimeError("boom")


def three_numbers(observation):
    """A policy of another environment: three numbers for the obstacle env's two."""
    return np.array([0.1, 0.2, 0.3])


def refused(capsys, argv: list[str], *messages: str) -> str:
    """Run ``shield argv`` in-process; it must exit 2 with one line on stderr holding the
    messages."""
    try:
        code = main(argv)
    except SystemExit as exit_info:  # argparse's errors
        code = exit_info.code
    assert code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    for message in messages:
        assert message in err, err
    return err


def test_a_policy_that_raises_at_every_step_fails_the_run_and_says_why(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["eval", "--env", ENV, "--policy", "test_cli_misuse:boom", *SHORT, "--compare",
                 "--out", str(out)])  # fmt: skip
    captured = capsys.readouterr()
    assert code == 1
    printed = " ".join(captured.out.split())  # the terminal's lines rejoined
    assert "faults in the shielded run: 4 of 4 steps: the policy raised RuntimeError: boom (4)" in (
        printed
    )
    assert captured.err.count("\n") == 1 and "every step faulted" in captured.err
    report = json.loads((out / "report.json").read_text())
    assert report["faults"]["shielded"] == {"the policy raised RuntimeError: boom": 4}
    for name in ("report.md", "report.html"):
        text = (out / name).read_text()
        assert "Faults" in text and "the policy raised RuntimeError: boom" in text


def test_a_policy_of_another_environment_is_refused_at_the_first_step(tmp_path, capsys):
    refused(capsys, ["eval", "--env", ENV, "--policy", "test_cli_misuse:three_numbers", *SHORT,
                     "--out", str(tmp_path / "run")],
            "does not fit", "shape (3,)", "another environment")  # fmt: skip


def test_a_model_of_another_environment_is_refused_before_it_runs(tmp_path, capsys):
    torch = pytest.importorskip("torch")
    program = torch.export.export(torch.nn.Linear(4, 2), (torch.zeros(4),))
    torch.export.save(program, tmp_path / "cartpole.pt")
    capsys.readouterr()  # torch's own warning on saving to a name not ending in .pt2
    refused(capsys, ["eval", "--env", "barrier_shield/IntegratorObstaclesDiscrete-v0", "--policy",
                     f"torch:{tmp_path / 'cartpole.pt'}", *SHORT, "--out", str(tmp_path / "run")],
            "observations of shape (4,)", "another environment")  # fmt: skip


def test_unusable_out_folders_are_refused(tmp_path, capsys):
    args = ["eval", "--env", ENV, "--policy", "random", *SHORT]
    refused(capsys, [*args, "--out", "/sys/barrier-shield-run"], "cannot write into --out")
    (tmp_path / "a_file").write_text("")
    refused(capsys, [*args, "--out", str(tmp_path / "a_file")], "is a file, not a folder")
    refused(capsys, [*args, "--out", str(tmp_path / "a_file" / "run")], "cannot write into")


def test_bad_numbers_are_refused(tmp_path, capsys):
    refused(capsys, ["demo", "--episodes", "0", "--out", str(tmp_path / "d")], "episodes must be")
    refused(capsys, ["demo", "--acc", "--dt", "nan"], "--duration and --dt")
    refused(capsys, ["demo", "--acc", "--duration", "1e12"], "integration steps")
    args = ["eval", "--env", ENV, "--policy", "random", "--out", str(tmp_path / "e")]
    refused(capsys, [*args, "--workers", "0"], "workers must be")
    refused(capsys, [*args, "--workers", "100000"], "workers must be")
    refused(capsys, [*args, "--seed", "-1"], "seed must be")
    refused(capsys, [*args, "--episodes", "10000000000"], "episodes must be")
    refused(capsys, [*args, "--episodes", "many"], "invalid int value")


def test_an_sb3_zip_of_another_algorithm_is_one_line(tmp_path, capsys):
    sb3 = pytest.importorskip("stable_baselines3")
    sb3.PPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=32, device="cpu").save(
        tmp_path / "ppo.zip"
    )
    refused(capsys, ["eval", "--env", "CartPole-v1", "--no-shield", "--policy",
                     f"sb3:DQN:{tmp_path / 'ppo.zip'}", *SHORT, "--out", str(tmp_path / "run")],
            "saved by another algorithm")  # fmt: skip


def test_report_folders_of_foreign_or_damaged_files_are_refused(tmp_path, capsys):
    folder = tmp_path / "foreign"
    folder.mkdir()
    (folder / "raw.jsonl").write_text('{"episode": 0, "steps": 2}\n')
    refused(capsys, ["report", str(folder)], "raw.jsonl", "no 'columns'")
    (folder / "raw.jsonl").write_bytes(bytes(range(256)) * 4)
    refused(capsys, ["report", str(folder)], str(folder / "raw.jsonl"), "not text")
    (folder / "raw.jsonl").unlink()
    (folder / "config.json").write_text("[1, 2]")
    refused(capsys, ["report", str(folder)], "config.json")
    refused(capsys, ["report", str(tmp_path / "nowhere")], "holds no finished episode")


@pytest.mark.parametrize(
    ("argv", "extra"),
    [
        (["demo", "--episodes", "1", "--workers", "1", "--out", "demo"], ".[torch]"),
        (["eval", "--env", ENV, "--policy", "torch:policy.pt", "--out", "run"], ".[torch]"),
        (["eval", "--env", "CartPole-v1", "--no-shield", "--policy", "sb3:DQN:policy.pt",
          "--out", "run"], ".[train]"),
    ],
)  # fmt: skip
def test_commands_that_need_a_missing_package_say_what_to_install(tmp_path, argv, extra):
    (tmp_path / "policy.pt").write_bytes(b"not read: the import fails first")
    blocked = ["torch"] if extra == ".[torch]" else ["stable_baselines3"]
    code = f"from shield.cli.main import main; raise SystemExit(main({argv!r}))"
    run = subprocess.run(
        python_without(blocked, code),
        capture_output=True, text=True, cwd=tmp_path, env=worktree_env(), timeout=300,
    )  # fmt: skip
    assert run.returncode == 2, run.stderr
    assert len(run.stderr.strip().splitlines()) == 1 and "Traceback" not in run.stderr
    assert f'pip install -e "{extra}"' in run.stderr
    if extra == ".[torch]":
        assert "pip install torch==2.13.0" in run.stderr
