"""Metrics and violation events of episode records, against direct recomputation."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from shield.reports.metrics import episode_metrics, summarize, violation_events

margin = st.none() | st.floats(-2, 2, allow_nan=False)


@st.composite
def records(draw, episode: int = 0):
    """An episode record as the recorder writes it, with two constraints."""
    n = draw(st.integers(0, 40))
    steps = st.lists
    columns = {
        "mode": draw(steps(st.sampled_from(["AC", "SC"]), min_size=n, max_size=n)),
        "intervened": draw(steps(st.booleans(), min_size=n, max_size=n)),
        "executed": draw(steps(st.integers(0, 2), min_size=n, max_size=n)),
        "proposed": draw(steps(st.integers(0, 2), min_size=n, max_size=n)),
        "reward": draw(steps(st.floats(-1, 1), min_size=n, max_size=n)),
        "collision": draw(steps(st.booleans(), min_size=n, max_size=n)),
        "speed": draw(steps(st.floats(0, 30), min_size=n, max_size=n)),
        "lane": draw(steps(st.integers(0, 3), min_size=n, max_size=n)),
        "fault": draw(steps(st.sampled_from(["", "", "boom"]), min_size=n, max_size=n)),
        "state": [[float(t)] for t in range(n)],
    }
    for name in ("a", "b"):
        columns[f"margins.{name}"] = draw(steps(margin, min_size=n, max_size=n))
        columns[f"executed_margins.{name}"] = draw(steps(margin, min_size=n, max_size=n))
    return {"episode": episode, "seed": episode, "steps": n, "columns": columns, "summary": {}}


@given(record=records())
def test_episode_metrics_match_a_direct_count(record):
    c, n = record["columns"], record["steps"]
    metrics = episode_metrics(record, step_seconds=0.5)
    assert metrics["length"] == n
    assert metrics["collision"] == any(c["collision"])
    assert np.isclose(metrics["reward"], sum(c["reward"]))
    changes = sum(c["executed"][t] != c["executed"][t - 1] for t in range(1, n))
    assert np.isclose(metrics["action_change_rate"], changes / max(n, 1))
    lanes = sum(c["lane"][t] != c["lane"][t - 1] for t in range(1, n))
    assert metrics["lane_changes"] == (lanes if n else None)
    assert np.isclose(metrics["time_in_sc"], c["mode"].count("SC") / max(n, 1))
    assert np.isclose(metrics["intervention_rate"], sum(c["intervened"]) / max(n, 1))
    assert metrics["faults"] == sum(f != "" for f in c["fault"])
    if n:
        assert np.isclose(metrics["distance"], 0.5 * sum(c["speed"]))
        executed = [v for k in ("a", "b") for v in c[f"executed_margins.{k}"] if v is not None]
        assert metrics["min_margin"] == (min(executed) if executed else None)


@given(record=records())
def test_violation_events_cover_every_negative_step_once_and_are_maximal(record):
    c, tol = record["columns"], 1e-6
    events = violation_events(record, tolerance=tol)

    def bad(name, t):
        values = (c[f"margins.{name}"][t], c[f"executed_margins.{name}"][t])
        return any(v is not None and v < -tol for v in values)

    for name in ("a", "b"):
        mine = [e for e in events if e["constraint"] == name]
        covered = [t for e in mine for t in range(e["step"], e["last_step"] + 1)]
        assert sorted(covered) == [t for t in range(record["steps"]) if bad(name, t)]
        for e in mine:
            assert not (e["step"] > 0 and bad(name, e["step"] - 1))
            assert not (e["last_step"] + 1 < record["steps"] and bad(name, e["last_step"] + 1))
            run = range(e["step"], e["last_step"] + 1)
            executed = [c[f"executed_margins.{name}"][t] for t in run]
            assert e["prevented"] == all(v is not None and v >= -tol for v in executed)
            assert e["state"] == c["state"][e["worst_step"]]
    collisions = [e["step"] for e in events if e["constraint"] == "collision"]
    assert collisions == [t for t, hit in enumerate(c["collision"]) if hit]


@given(batch=st.lists(records(), min_size=1, max_size=5))
def test_the_summary_weighs_rates_by_steps_and_rates_episodes_for_collisions(batch):
    for i, record in enumerate(batch):
        record["episode"] = i
    summary = summarize(batch)
    steps = sum(r["steps"] for r in batch)
    assert summary["steps"] == steps and summary["episodes"] == len(batch)
    assert np.isclose(
        summary["collision_rate"], np.mean([any(r["columns"]["collision"]) for r in batch])
    )
    if steps:
        in_sc = sum(r["columns"]["mode"].count("SC") for r in batch)
        assert np.isclose(summary["time_in_sc"], in_sc / steps)
