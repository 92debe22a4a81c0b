"""The reports say the same in report.md and report.html, name the preset chosen, explain what a
reader could misread (negative margins without collisions, events not prevented), and never
drop an episode, or a run's incompleteness, without saying so."""

from __future__ import annotations

import html
import json
import re

import pytest

from shield.cli.main import main
from shield.evaluation.recorder import EpisodeLog
from shield.reports.document import render_html, render_markdown
from shield.reports.report import build_report

ENV = "barrier_shield/IntegratorObstacles-v0"
PLOTS_SENTENCE = "The plots are in `report.html`."


def words_of_markdown(text: str) -> set[str]:
    text = text.replace(PLOTS_SENTENCE, "")  # the HTML shows the plots themselves there
    return set(re.findall(r"[^\s|`*#]+", re.sub(r"\|(---\|)+", " ", text)))


def words_of_html(text: str) -> set[str]:
    text = re.sub(r"<figure>.*?</figure>", " ", text)
    return set(re.findall(r"[^\s|`*#]+", html.unescape(re.sub(r"<[^>]+>", " ", text))))


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    out = tmp_path_factory.mktemp("compared") / "run"
    # full speed at the first disc: the raw run hits it, the shield prevents it
    assert main(["eval", "--env", ENV, "--policy", "test_policies:straight_ahead", "--episodes",
                 "1", "--max-steps", "40", "--compare", "--out", str(out)]) == 0  # fmt: skip
    return out


def test_markdown_and_html_carry_the_same_content(compared):
    markdown = (compared / "report.md").read_text()
    page = (compared / "report.html").read_text()
    assert words_of_markdown(markdown) - words_of_html(page) == set()
    for text in (markdown, page):
        assert "Outcomes" in text and "means the executed action kept" in text
        assert "Episodes" in text and "collision: 1" in text


def test_the_preset_chosen_is_named_and_unprevented_events_are_explained(compared):
    report = json.loads((compared / "report.json").read_text())
    assert report["preset"] == "integrator-obstacles"
    assert any(not e["prevented"] for e in report["violations"])  # the raw run's
    for text in ((compared / "report.md").read_text(), (compared / "report.html").read_text()):
        assert "automatic: integrator-obstacles" in text
        assert "not prevented" in text and "executed unchecked" in text


def shielded_record_below_zero(dip: float = -0.2) -> dict:
    """A shielded episode whose executed margin dips to ``dip`` below zero, without a
    collision."""
    log = EpisodeLog(0, 0, run="shielded")
    for margin in (0.5, dip, 0.3):
        log.step({"margins": {"gap": margin}, "executed_margins": {"gap": margin},
                  "mode": "SC" if margin < 0 else "AC", "intervened": margin < 0},
                 reward=1.0, collision=False)  # fmt: skip
    return log.finish(outcome="time limit")


def test_a_negative_margin_without_a_collision_is_explained():
    runs = {"shielded": [shielded_record_below_zero()]}
    report = build_report({"config": {"env_id": "x", "episodes": 1}, "runs": ["shielded"]}, runs)
    assert report["summary"]["shielded"]["min_margin"] == -0.2
    for text in (render_markdown(report), render_html(report, runs)):
        assert "is negative" in text and "with no collision" in text


def test_a_round_off_margin_below_zero_is_no_violation():
    runs = {"shielded": [shielded_record_below_zero(dip=-1.4e-17)]}  # an optimal QP's round-off
    report = build_report({"config": {"env_id": "x", "episodes": 1}, "runs": ["shielded"]}, runs)
    assert report["violations"] == []
    for text in (render_markdown(report), render_html(report, runs)):
        assert "is negative" not in text


def test_a_cut_line_and_an_interrupted_run_are_reported(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["eval", "--env", ENV, "--policy", "random", "--episodes", "3", "--max-steps",
                 "10", "--out", str(out)]) == 0  # fmt: skip
    lines = (out / "shielded.jsonl").read_text().splitlines(keepends=True)
    (out / "shielded.jsonl").write_text(lines[0] + lines[1][: len(lines[1]) // 2])
    capsys.readouterr()
    assert main(["report", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"{out}/shielded.jsonl line 2 was cut short" in err and "Traceback" not in err
    report = json.loads((out / "report.json").read_text())
    assert report["cut_lines"] == [{"file": "shielded.jsonl", "line": 2}]
    assert report["completion"] == {"finished": 1, "planned": 3, "complete": False}
    for text in ((out / "report.md").read_text(), (out / "report.html").read_text()):
        assert "shielded.jsonl" in text and "line 2 was cut short" in text
        assert "finished 1 of 3 planned episodes" in text
