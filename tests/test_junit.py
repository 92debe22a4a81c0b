"""``--junit`` and ``--fail-on``: the JUnit XML validates against the schema CI servers read
(``tests/data/junit.xsd``) and parses with junitparser, it holds a case per episode and
criterion with the report's failures, and the exit code follows ``--fail-on``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import xmlschema
from junitparser import Failure, JUnitXml

from shield.cli.main import main
from shield.reports.junit import CRITERIA, failed, junit_xml

SCHEMA = xmlschema.XMLSchema(Path(__file__).with_name("data") / "junit.xsd")
SEEKER = ["--env", "barrier_shield/UnicycleObstacle-v0",
          "--policy", "shield.envs.unicycle:obstacle_seeker",
          "--episodes", "3", "--max-steps", "150"]  # fmt: skip


def evaluate(tmp_path: Path, capsys, *extra: str) -> tuple[int, dict, Path]:
    out, junit = tmp_path / "run", tmp_path / "results.xml"
    code = main(["eval", *SEEKER, "--compare", "--out", str(out), "--junit", str(junit), *extra])
    capsys.readouterr()
    return code, json.loads((out / "report.json").read_text()), junit


def test_the_junit_xml_validates_and_holds_every_episode_and_criterion(tmp_path, capsys):
    code, report, junit = evaluate(tmp_path, capsys)
    assert code == 0
    SCHEMA.validate(str(junit))
    suites = {suite.name: suite for suite in JUnitXml.fromfile(str(junit))}
    assert set(suites) == {"raw", "shielded"}
    for run, suite in suites.items():
        cases = list(suite)
        assert suite.tests == len(cases) == 3 * len(CRITERIA)
        failures = [c for c in cases if any(isinstance(r, Failure) for r in c.result)]
        assert suite.failures == len(failures)
        collided = {e["episode"] for e in report["episodes"][run] if e["collision"]}
        failed_collision = {int(c.name.split()[1]) for c in failures
                            if c.name.endswith(": no collision")}  # fmt: skip
        assert failed_collision == collided
    assert suites["raw"].failures > 0  # the seeker drives into the obstacle
    assert suites["shielded"].failures == 0


def test_fail_on_collision_judges_the_shielded_run(tmp_path, capsys):
    code, _, _ = evaluate(tmp_path, capsys, "--fail-on", "collision")
    assert code == 0  # the shielded run holds
    out = tmp_path / "raw"
    argv = ["eval", *SEEKER, "--no-shield", "--out", str(out), "--fail-on", "collision"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--fail-on collision" in err and "raw episode" in err
    # `shield report` judges a folder again
    assert main(["report", str(out), "--fail-on", "violation"]) == 1
    capsys.readouterr()


def test_the_rss_threshold_decides_the_rss_criterion():
    report = {
        "config": {"env_id": "highway-fast-v0"}, "preset": "highway-discrete", "runs": ["shielded"],
        "summary": {"shielded": {}},
        "episodes": {"shielded": [
            {"episode": 0, "seed": 0, "outcome": "time limit", "collision": False,
             "ego_at_fault": None, "rss_dangerous_time": 2.0, "faults": 0},
        ]},
    }  # fmt: skip
    assert failed(report, "violation", rss_limit_s=1.0) == [
        "shielded episode 0: RSS-dangerous time at most 1 s"
    ]
    assert failed(report, "violation", rss_limit_s=2.0) == []
    assert failed(report, "collision") == []
    SCHEMA.validate(junit_xml(report, 1.0))
    with pytest.raises(ValueError, match="--fail-on must be one of"):
        failed(report, "anything")


@pytest.mark.parametrize("limit", ["nan", "-1", "inf"])
def test_a_threshold_that_is_no_duration_is_refused(tmp_path, capsys, limit):
    argv = ["eval", *SEEKER[:6], "--episodes", "1", "--max-steps", "2", "--out",
            str(tmp_path / "run"), "--rss-dangerous-max", limit]  # fmt: skip
    assert main(argv) == 2
    assert "--rss-dangerous-max must be seconds >= 0" in capsys.readouterr().err
