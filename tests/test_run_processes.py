"""`shield eval`'s processes, tried for real: the workers die with a parent killed by SIGKILL,
and Ctrl-C ends the run with a message and the report of the finished episodes (exit 130)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from _blocked_imports import worktree_env

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")

# long enough never to finish before the signal, short episodes so the first one ends soon
LONG_RUN = ["eval", "--env", "barrier_shield/IntegratorObstacles-v0", "--policy", "random",
            "--episodes", "20000", "--max-steps", "5", "--workers", "2",
            "--out", "run"]  # fmt: skip
STARTUP_S = 240  # two workers importing the stack on a loaded two-core machine


def children(pid: int) -> dict[int, str]:
    """The live child processes of ``pid`` and their command lines (from /proc)."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rpartition(")")[2].split()
            command = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            found[int(entry.name)] = command
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
    except OSError:
        return False
    return state != "Z"


def survivors(family: dict[int, str], seconds: float = 10.0) -> dict[int, str]:
    """The processes of ``family`` still alive after waiting up to ``seconds`` for them to go
    (a worker or the resource tracker takes a moment to notice its parent is gone)."""
    deadline = time.monotonic() + seconds
    while any(alive(pid) for pid in family) and time.monotonic() < deadline:
        time.sleep(0.1)
    return {pid: family[pid] for pid in family if alive(pid)}


def default_sigint() -> None:
    """In the child before ``exec``: SIGINT to its default, as a shell starts a command (a test
    runner's worker may itself ignore SIGINT, and an ignored signal stays ignored across
    ``exec``: Python would then install no KeyboardInterrupt handler)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start_long_run(folder: Path) -> subprocess.Popen:
    process = subprocess.Popen(
        [sys.executable, "-m", "shield.cli.main", *LONG_RUN],
        cwd=folder, env=worktree_env(COLUMNS="120"), stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, start_new_session=True, preexec_fn=default_sigint,
    )  # fmt: skip
    log = folder / "run" / "shielded.jsonl"
    deadline = time.monotonic() + STARTUP_S
    while not (log.exists() and log.stat().st_size) and process.poll() is None:
        assert time.monotonic() < deadline, "no episode finished"
        time.sleep(0.2)
    assert process.poll() is None, process.communicate()
    return process


def test_workers_die_with_a_parent_killed_by_sigkill(tmp_path):
    process = start_long_run(tmp_path)
    family = children(process.pid)
    try:
        workers = [pid for pid, command in family.items() if "spawn_main" in command]
        assert len(workers) == 2, family
        os.kill(process.pid, signal.SIGKILL)
        process.wait(timeout=30)
        left = survivors(family)
        assert not left, f"still running after their parent was killed: {left}"
    finally:
        for pid in children(process.pid) | family:
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
        process.kill()
        process.communicate()


def test_ctrl_c_reports_the_finished_episodes_and_exits_130(tmp_path):
    process = start_long_run(tmp_path)
    family = children(process.pid)
    try:
        os.killpg(process.pid, signal.SIGINT)  # a terminal's Ctrl-C: the whole process group
        err = process.communicate(timeout=120)[1]
        left = survivors(family)  # before the clean-up below kills any
    finally:
        process.kill()
        for pid in family:
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
    assert process.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    assert len(err.strip().splitlines()) == 1 and "interrupted: finished" in err
    report = (tmp_path / "run" / "report.md").read_text()
    assert "finished" in report and "of 20000 planned episodes" in report
    assert "of 20000 planned episodes" in (tmp_path / "run" / "report.html").read_text()
    assert not left, f"still running after the run ended: {left}"
