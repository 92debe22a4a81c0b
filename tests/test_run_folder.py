"""A reused --out folder never mixes two runs: it is refused, resumed (the same configuration,
finished episodes skipped, the totals of an uninterrupted run) or overwritten."""

from __future__ import annotations

import json

from shield.cli.main import main
from shield.evaluation.recorder import read_episodes

ENV = "barrier_shield/IntegratorObstacles-v0"
EVAL = ["eval", "--env", ENV, "--policy", "random", "--max-steps", "15"]


def without_latency(records: list[dict]) -> list[dict]:
    for record in records:
        record["columns"].pop("latency_s", None)
    return records


def test_a_folder_holding_a_previous_run_is_refused(tmp_path, capsys):
    out = tmp_path / "run"
    assert main([*EVAL, "--episodes", "2", "--compare", "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    # another seed, another episode count, only the shielded run: the stale raw.jsonl would be
    # compared against the new run
    assert main([*EVAL, "--episodes", "1", "--seed", "5", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "holds a previous run" in err and "--resume" in err and "--overwrite" in err
    assert len(err.strip().splitlines()) == 1
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_overwrite_removes_every_file_of_the_previous_run(tmp_path):
    out = tmp_path / "run"
    assert main([*EVAL, "--episodes", "2", "--compare", "--out", str(out)]) == 0
    (out / "notes.txt").write_text("mine")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert (
        main([*EVAL, "--episodes", "1", "--overwrite", "--policy", "typo", "--out", str(out)]) == 2
    )
    assert {
        p.name: p.read_bytes() for p in out.iterdir()
    } == before  # a refused run removes nothing
    assert main([*EVAL, "--episodes", "1", "--seed", "5", "--overwrite", "--out", str(out)]) == 0
    assert not (out / "raw.jsonl").exists() and (out / "notes.txt").read_text() == "mine"
    report = json.loads((out / "report.json").read_text())
    assert report["runs"] == ["shielded"] and report["config"]["seed"] == 5
    assert [e["seed"] for e in report["episodes"]["shielded"]] == [5]


def test_resume_runs_only_the_missing_episodes_and_equals_an_uninterrupted_run(tmp_path, capsys):
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    args = [*EVAL, "--episodes", "3", "--seed", "2", "--compare"]
    assert main([*args, "--out", str(whole)]) == 0
    assert main([*args, "--out", str(cut)]) == 0
    # as a kill leaves it: raw has one finished episode, shielded two and a line cut short
    raw, shielded = (cut / "raw.jsonl").read_text(), (cut / "shielded.jsonl").read_text()
    (cut / "raw.jsonl").write_text(raw.splitlines(keepends=True)[0])
    lines = shielded.splitlines(keepends=True)
    (cut / "shielded.jsonl").write_text("".join(lines[:2]) + lines[2][:40])
    capsys.readouterr()
    assert main([*args, "--seed", "3", "--resume", "--out", str(cut)]) == 2
    assert "seed 2 there, 3 here" in capsys.readouterr().err
    assert main([*args, "--resume", "--out", str(cut)]) == 0
    for run in ("raw", "shielded"):
        ours = without_latency(
            sorted(read_episodes(cut / f"{run}.jsonl"), key=lambda r: r["episode"])
        )
        assert ours == without_latency(read_episodes(whole / f"{run}.jsonl"))
    report = json.loads((cut / "report.json").read_text())
    assert report["completion"] == {"finished": 6, "planned": 6, "complete": True}
    assert report["summary"]["raw"]["episodes"] == report["summary"]["shielded"]["episodes"] == 3
