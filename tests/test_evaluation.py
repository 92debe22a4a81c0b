"""`shield eval` and `shield report`: the same results whatever the worker count, every file
written, reports rendered again from the logs alone, and clear errors on misuse."""

from __future__ import annotations

import json

import pytest

from shield.cli.main import main
from shield.evaluation.runner import EvalConfig, run_evaluation
from shield.reports.report import write_reports

ENV = "barrier_shield/IntegratorObstacles-v0"


def without_latency(report: dict) -> dict:
    for summary in report["summary"].values():
        summary.pop("latency_median_us")
        summary.pop("latency_p99_us")
    report.pop("comparison", None)
    return report


def test_results_are_identical_whatever_the_worker_count(tmp_path):
    config = EvalConfig(ENV, "random", episodes=4, seed=7, max_steps=40)
    one = run_evaluation(config, tmp_path / "one", ("raw", "shielded"), workers=1)
    two = run_evaluation(config, tmp_path / "two", ("raw", "shielded"), workers=2)
    for run in ("raw", "shielded"):
        for a, b in zip(one[run], two[run], strict=True):
            a["columns"].pop("latency_s"), b["columns"].pop("latency_s")
            assert a == b
    reports = [without_latency(write_reports(tmp_path / d)) for d in ("one", "two")]
    assert reports[0] == reports[1]


def test_the_report_holds_the_schema_and_the_shield_prevents_the_raw_runs_violations(tmp_path):
    config = EvalConfig(
        "barrier_shield/IntegratorObstaclesDiscrete-v0", "random", episodes=3, max_steps=60
    )
    run_evaluation(config, tmp_path, ("raw", "shielded"))
    report = write_reports(tmp_path)
    assert {"schema", "version", "config", "runs", "summary", "episodes", "violations"} <= set(
        report
    )
    assert report["config"]["env_id"] == config.env_id and report["comparison"]
    for event in report["violations"]:
        assert {"episode", "step", "constraint", "margin", "state", "proposed", "executed"} <= set(
            event
        )
        if event["run"] == "shielded":
            assert event["prevented"] and event["constraint"] != "collision"
        else:
            assert not event["prevented"]
    assert report["summary"]["shielded"]["collisions"] == 0
    html = (tmp_path / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 3 and "Violation events" in html
    assert "| metric | raw | shielded |" in (tmp_path / "report.md").read_text()
    assert json.loads((tmp_path / "report.json").read_text()) == report


def test_shield_eval_and_shield_report_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["eval", "--env", ENV, "--policy", "random", "--episodes", "2", "--max-steps", "30"]
    assert main([*args, "--seed", "3", "--out", str(out)]) == 0
    assert "collision_rate" in capsys.readouterr().out
    first = json.loads((out / "report.json").read_text())
    (out / "report.json").unlink()
    assert main(["report", str(out)]) == 0
    assert without_latency(json.loads((out / "report.json").read_text())) == without_latency(first)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--env", "NoSuchEnv-v9", "--policy", "random"], "unknown environment"),
        (["--env", ENV, "--policy", "nonsense"], "unknown policy spec"),
        (["--env", ENV, "--policy", "random", "--episodes", "0"], "episodes"),
        (["--env", ENV, "--policy", "random", "--preset", "nope"], "unknown preset"),
        (["--env", "CartPole-v1", "--policy", "random"], "no preset knows"),
    ],
)
def test_misuse_of_shield_eval_says_what_is_wrong(tmp_path, capsys, args, message):
    assert main(["eval", *args, "--out", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err


def test_a_raw_run_needs_no_preset_and_report_needs_a_log(tmp_path, capsys):
    out = tmp_path / "cartpole"
    assert main(["eval", "--env", "CartPole-v1", "--policy", "random", "--episodes", "2",
                 "--no-shield", "--out", str(out)]) == 0  # fmt: skip
    assert json.loads((out / "report.json").read_text())["summary"]["raw"]["episodes"] == 2
    assert main(["report", str(tmp_path / "empty")]) == 2
    assert "holds no finished episode" in capsys.readouterr().err


def test_an_intersection_episode_before_does_not_change_a_highway_episode():
    """intersection-v0 changes IDMVehicle's class parameters for the whole process when it
    resets; an evaluation's highway episode must not depend on that having happened."""
    from highway_env.vehicle.behavior import IDMVehicle

    from shield.evaluation.environments import make_env
    from shield.evaluation.runner import EpisodeRunner

    config = EvalConfig("highway-fast-v0", "random", 1, seed=3, max_steps=6)

    def record() -> str:
        episode = EpisodeRunner(config, shielded=True).run("shielded", 0)
        episode["columns"].pop("latency_s")
        return json.dumps(episode, sort_keys=True)

    before = record()
    defaults = IDMVehicle.DISTANCE_WANTED, IDMVehicle.COMFORT_ACC_MAX
    make_env("intersection-v0").reset(seed=0)
    assert defaults != (IDMVehicle.DISTANCE_WANTED, IDMVehicle.COMFORT_ACC_MAX)
    assert record() == before
    assert defaults == (IDMVehicle.DISTANCE_WANTED, IDMVehicle.COMFORT_ACC_MAX)
