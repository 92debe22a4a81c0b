"""The run log loses nothing: one flushed line per finished episode, surviving a kill."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from shield.evaluation.recorder import EpisodeRecorder, read_episodes
from shield.runtime.core import Shield
from shield.runtime.monitors import BarrierMonitor
from verifiers import FilterConfig, SafetyFilter
from verifiers.systems import CircularObstacle, obstacle_barriers, unicycle_system


def test_episodes_keep_every_step_as_columns(tmp_path):
    system = unicycle_system()
    low, high = np.array([-2.0, -3.0]), np.array([2.0, 3.0])
    monitor = BarrierMonitor(
        SafetyFilter(
            system,
            obstacle_barriers(system, [CircularObstacle(1.0, 0.0, 0.5)]),
            FilterConfig(n_inputs=2, lower=low, upper=high),
        )
    )
    shield = Shield([monitor], lambda x: np.array([-2.0, 0.0]), low, high)
    path = tmp_path / "run.jsonl"
    with EpisodeRecorder(path) as recorder:
        for episode in range(2):
            recorder.begin(episode, seed=10 + episode, env="unicycle")
            x = np.array([-1.0, 0.0, 0.0, 1.0])
            for t in range(5):
                decision = shield.step(x, np.array([2.0, 0.0]) if t != 3 else np.array([np.nan, 0]))
                recorder.step(decision, reward=1.0)
                x = system.step(x, decision.executed, 0.05)
            recorder.end(collided=False)
    episodes = read_episodes(path)
    assert [e["episode"] for e in episodes] == [0, 1] and episodes[1]["seed"] == 11
    columns = episodes[0]["columns"]
    assert episodes[0]["steps"] == 5 and len(columns["mode"]) == 5
    assert len(columns["margins.obstacle_0"]) == 5 and columns["reward"] == [1.0] * 5
    assert columns["fault"][3] == "the proposed action is invalid: it contains NaN or inf"
    assert columns["proposed"][3][0] is None  # NaN is stored as null, the file stays valid JSON
    assert episodes[0]["summary"] == {"collided": False}


WRITER = """
import sys, time
from shield.evaluation.recorder import EpisodeRecorder
recorder = EpisodeRecorder(sys.argv[1])
for episode in range(3):
    recorder.begin(episode)
    for t in range(100):
        recorder.step(None, value=float(t))
    recorder.end(done=True)
recorder.begin(3)
recorder.step(None, value=0.0)
print("ready", flush=True)
time.sleep(60)
"""


def test_a_run_killed_mid_episode_keeps_every_finished_episode(tmp_path):
    path = tmp_path / "run.jsonl"
    process = subprocess.Popen(
        [sys.executable, "-c", WRITER, str(path)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert process.stdout.readline().strip() == "ready"
        os.kill(process.pid, signal.SIGKILL)
    finally:
        process.wait(timeout=30)
    episodes = read_episodes(path)
    assert [e["episode"] for e in episodes] == [0, 1, 2]
    assert all(e["steps"] == 100 for e in episodes)


def test_a_line_cut_short_at_the_end_is_ignored_and_damage_elsewhere_is_reported(tmp_path):
    path = tmp_path / "run.jsonl"
    path.write_text('{"episode": 0, "steps": 0}\n{"episode": 1, "ste')
    assert [e["episode"] for e in read_episodes(path)] == [0]
    path.write_text('{"episode": 0, "ste\n{"episode": 1, "steps": 0}\n')
    with pytest.raises(ValueError, match="line 1"):
        read_episodes(path)


def test_steps_need_an_episode():
    recorder = EpisodeRecorder(os.devnull)
    with pytest.raises(RuntimeError, match="begin"):
        recorder.step(None, value=1.0)
    recorder.close()
