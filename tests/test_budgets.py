"""Budgets hold and a seed gives the same answer under any load: the learner loop decides by
counts (rounds, epochs, samples, boxes), the clock is only a safety stop that says it was hit,
``--method all`` learns once, every long stage reports progress, and a failed certification of
a system without a barrier says why."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from _limits import SAFETY_STOP

from shield.cli.main import main
from verifiers.certify.certificate import certify, certify_all
from verifiers.certify.problems.catalogue import problem
from verifiers.certify.problems.files import problem_from_data
from verifiers.certify.problems.trajectories import unsafe_trajectory

pytest.importorskip("torch")

UNSAFE_SYSTEM = {  # the unsafe disc at the stable equilibrium that the initial set flows into
    "name": "sink", "variables": ["x", "y"], "field": ["y", "-x - y + x**3 / 3"],
    "domain": {"low": [-3, -2], "high": [2.5, 1]},
    "initial": {"ball": {"centre": [1.5, 0], "radius": 0.5}},
    "unsafe": {"ball": {"centre": [0, 0], "radius": 0.1}},
}  # fmt: skip


def _burn(count: int) -> list[subprocess.Popen]:
    """``count`` processes spinning on the CPU (a loaded machine)."""
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(count)]


def test_a_verdict_is_the_same_under_load_as_idle():
    idle = certify(
        problem("jet_engine"), "bounds", seed=3, recheck_samples=0, time_limit=SAFETY_STOP
    )
    burners = _burn(3)
    try:
        loaded = certify(
            problem("jet_engine"), "bounds", seed=3, recheck_samples=0, time_limit=SAFETY_STOP
        )
    finally:
        for process in burners:
            process.kill()
    assert idle["certified"] == loaded["certified"]
    assert idle["iterations"] == loaded["iterations"]
    assert idle["barrier"] == loaded["barrier"]  # the same floats, weight for weight
    assert [c["boxes_examined"] for c in idle["conditions"].values()] == [
        c["boxes_examined"] for c in loaded["conditions"].values()]  # fmt: skip


def test_a_budget_too_small_stops_the_loop_and_says_so():
    data = certify(problem("barr_3"), "bounds", seed=0, time_limit=0.3, recheck_samples=0)
    assert data["time_limit_hit"] and not data["certified"] and not data["validated"]
    # the stop is honoured within training's epochs, not after the whole round
    assert data["timings"]["learner_seconds"] + data["timings"]["verifier_seconds"] < 5.0


def test_method_all_learns_once_and_hands_the_barrier_to_each_verifier(monkeypatch):
    from verifiers.certify import cegis

    calls = []
    real = cegis.synthesise
    monkeypatch.setattr(cegis, "synthesise", lambda *a, **k: calls.append(k) or real(*a, **k))
    sampling, bounds, sos = certify_all(problem("jet_engine"), seed=0, recheck_samples=1000)
    assert len(calls) == 1
    assert sampling["barrier"] == bounds["barrier"]
    assert sampling["method"] == "sampling" and bounds["method"] == "bounds"
    assert sampling["validated"] and not sampling["certified"] and bounds["certified"]
    assert sos["method"] == "sos" and sos["certified"]
    assert sampling["timings"]["learning_shared"] and bounds["timings"]["learning_shared"]
    assert sampling["recheck"] is bounds["recheck"]  # one barrier, re-checked once


def test_every_stage_reports_progress():
    lines: list[str] = []
    certify(
        problem("jet_engine"),
        "bounds",
        seed=0,
        recheck_samples=1000,
        progress=lines.append,
        time_limit=SAFETY_STOP,
    )
    text = "\n".join(lines)
    assert "round 1 of 10: training" in text and "counterexamples" in text
    assert "boxes bounded" in text and "open" in text and "re-checking" in text
    lines.clear()
    certify(problem("jet_engine"), "sos", recheck_samples=1000, progress=lines.append)
    assert any(line.startswith("SOS: degree 2") for line in lines)


def test_a_system_without_a_barrier_shows_the_trajectory_that_proves_it(tmp_path, capsys):
    witness = unsafe_trajectory(problem_from_data(UNSAFE_SYSTEM))
    assert witness is not None and problem_from_data(UNSAFE_SYSTEM).unsafe.contains(
        witness.end[None])[0]  # fmt: skip
    path = tmp_path / "sink.yaml"
    path.write_text(json.dumps(UNSAFE_SYSTEM))  # JSON is YAML
    out = tmp_path / "sink.json"
    code = main(["verify", "--file", str(path), "--method", "sos", "--out", str(out)])
    assert code == 1
    printed = capsys.readouterr().out.replace("\n", " ")
    assert "no barrier exists" in printed and "reaches the unsafe" in printed
    assert json.loads(out.read_text())["unsafe_trajectory"]["time"] > 0


def test_no_trajectory_is_reported_for_a_system_that_has_a_barrier():
    assert unsafe_trajectory(problem("jet_engine")) is None
    with pytest.raises(ValueError, match="has inputs"):
        unsafe_trajectory(problem("unicycle_obstacle"))
