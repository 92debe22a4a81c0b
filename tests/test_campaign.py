"""``shield campaign``: the grid, the same rows on the process pool, in one process and on a
local Ray, a killed campaign resumed to the same table, the tables and the summary's intervals,
and misuse refused in one line."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml
from _blocked_imports import ROOT, python_without, worktree_env
from hypothesis import given
from hypothesis import strategies as st
from scipy import stats
from test_cli_misuse import refused

from shield.campaigns.backends import LocalBackend
from shield.campaigns.plan import campaign_from_dict, read_campaign
from shield.campaigns.rows import COLUMNS, MEASURED
from shield.campaigns.run import check_cells, run_campaign
from shield.campaigns.summary import mean_interval, summarize_cells
from shield.cli.main import main
from shield.reports.metrics import EPISODE_METRICS

SWEEP = ROOT / "examples" / "campaigns" / "density_sweep.yaml"
# the shipped sweep's grid (2 densities x 3 policies), with the raw policy and one shield (the
# learned preset takes 20 s to build in each worker) and 3 steps an episode, for the test's time
SMALL = {"max_steps": 3, "shields": ["none", "highway-discrete"]}


def sweep(**changes) -> dict:
    """The shipped campaign file's content, with ``changes``."""
    return {**yaml.safe_load(SWEEP.read_text()), **SMALL, **changes}


def reproducible(rows: list[dict]) -> list[dict]:
    """The rows without their measured latencies."""
    return [{k: v for k, v in row.items() if k not in MEASURED} for row in rows]


def table(out: Path) -> list[dict]:
    return pq.read_table(out / "episodes.parquet").to_pylist()


def test_the_grid_is_every_env_policy_shield_style_and_seed_in_order():
    campaign = campaign_from_dict(
        sweep(seeds=[0, 100], styles=["hybrid", "switch"],
              shields=["none", "highway-discrete", {"preset": "auto", "style": "filter"}])
    )  # fmt: skip
    # 2 envs x 3 policies x (none + discrete in 2 styles + auto/filter) x 2 seeds
    assert len(campaign.cells) == 2 * 3 * 4 * 2
    first = campaign.cells[:8]
    assert [(c.shield, c.style, c.seed) for c in first] == [
        ("none", None, 0), ("none", None, 100),
        ("highway-discrete", "hybrid", 0), ("highway-discrete", "hybrid", 100),
        ("highway-discrete", "switch", 0), ("highway-discrete", "switch", 100),
        ("auto", "filter", 0), ("auto", "filter", 100),
    ]  # fmt: skip
    assert [c.index for c in campaign.cells] == list(range(48))
    assert campaign.cells[0].env_kwargs == {"config": {"vehicles_density": 1.0}}
    assert campaign.cells[0].run == "raw" and campaign.cells[2].run == "shielded"
    assert campaign.config(campaign.cells[6]).preset is None  # auto: chosen from the env


def test_the_rows_are_the_same_in_one_process_and_on_the_pool(tmp_path):
    campaign = campaign_from_dict(sweep(episodes=2))
    for name, backend in (("serial", LocalBackend(1)), ("pool", LocalBackend(2))):
        run_campaign(campaign, tmp_path / name, backend)
    assert len(table(tmp_path / "pool")) == len(campaign.cells) * 2
    assert reproducible(table(tmp_path / "serial")) == reproducible(table(tmp_path / "pool"))


def test_the_acceptance_sweep_on_the_pool_on_ray_and_killed_and_resumed(tmp_path):
    """2 densities x 2 shield settings x 3 policies x 20 episodes: on the pool, on a local Ray
    (2 CPUs), and on the pool killed (SIGKILL) once about half its episodes are logged, then
    resumed: the same table each time."""
    pytest.importorskip("ray")
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(sweep()))
    whole, on_ray, killed = tmp_path / "whole", tmp_path / "ray", tmp_path / "killed"
    assert main(["campaign", str(path), "--workers", "2", "--out", str(whole)]) == 0
    argv = ["campaign", str(path), "--backend", "ray", "--workers", "2", "--out", str(on_ray)]
    assert main(argv) == 0
    assert reproducible(table(on_ray)) == reproducible(table(whole))
    assert all(r["latency_median_us"] > 0 for r in table(on_ray) if r["shield"] != "none")
    command = [sys.executable, "-m", "shield", "campaign", str(path), "--workers", "2"]
    process = subprocess.Popen(
        [*command, "--out", str(killed)], env=worktree_env(), cwd=tmp_path,
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )  # fmt: skip
    log, planned = killed / "episodes.jsonl", 2 * 2 * 3 * 20
    deadline = time.monotonic() + 300  # a safety stop for a campaign that hangs
    while process.poll() is None and time.monotonic() < deadline:
        if log.exists() and log.read_bytes().count(b"\n") >= planned // 2:
            process.send_signal(signal.SIGKILL)
            break
        time.sleep(0.05)
    process.wait(timeout=60)
    assert process.returncode == -signal.SIGKILL, process.stderr.read()
    logged = log.read_bytes().count(b"\n")
    assert planned // 2 <= logged < planned
    assert not (killed / "episodes.parquet").exists()
    refused_again = subprocess.run([*command, "--out", str(killed)], env=worktree_env(),
                                   cwd=tmp_path, capture_output=True, text=True)  # fmt: skip
    assert refused_again.returncode == 2 and "--resume" in refused_again.stderr
    assert main(["campaign", str(path), "--workers", "2", "--out", str(killed), "--resume"]) == 0
    assert reproducible(table(killed)) == reproducible(table(whole))
    assert len(table(whole)) == planned
    kept, uninterrupted = (
        [{k: v for k, v in cell.items() if k != "latency_median_us"} for cell in summary]
        for summary in (json.loads((o / "summary.json").read_text()) for o in (killed, whole))
    )
    assert kept == uninterrupted


def test_the_tables_hold_every_row_and_the_report_its_figures(tmp_path, capsys):
    path = tmp_path / "small.yaml"
    path.write_text(yaml.safe_dump(sweep(episodes=2, policies=["random"])))
    out = tmp_path / "out"
    assert main(["campaign", str(path), "--workers", "1", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "campaign density sweep" in printed
    rows = table(out)
    assert [(r["cell"], r["episode"]) for r in rows] == [(c, e) for c in range(4) for e in (0, 1)]
    assert list(rows[0]) == list(COLUMNS)
    assert {r["density"] for r in rows} == {1.0, 1.5}
    assert {r["seed"] for r in rows} == {0, 1}
    assert [r["preset"] for r in rows[:4]] == ["highway-discrete"] * 4  # it judges the raw runs
    with (out / "episodes.csv").open() as file:
        from_csv = list(csv.DictReader(file))
    assert len(from_csv) == len(rows) and list(from_csv[0]) == list(COLUMNS)
    for row, text in zip(rows, from_csv, strict=True):
        for key in ("mean_speed", "reward", "min_margin"):
            assert (text[key] == "" and row[key] is None) or float(text[key]) == row[key]
        assert text["collision"] == ("true" if row["collision"] else "false")
    html = (out / "report.html").read_text()
    assert html.count("<img") == 2  # per cell, and against density (two densities)
    assert "Campaign report: density sweep" in (out / "report.md").read_text()
    summary = json.loads((out / "summary.json").read_text())
    assert summary == summarize_cells(rows)


def test_every_episode_metric_has_a_typed_column():
    assert set(EPISODE_METRICS) <= set(COLUMNS)
    assert set(COLUMNS.values()) <= {"int", "float", "str", "bool"}


def _row(cell: int, collision: bool, speed: float, length: int = 10) -> dict:
    row = dict.fromkeys(COLUMNS)
    row.update(cell=cell, env="e", policy="p", shield="none", first_seed=0, collision=collision,
               ego_at_fault=collision, mean_speed=speed, length=length, reward=1.0,
               intervention_rate=0.5, time_in_sc=0.0, faults=0, success=None)  # fmt: skip
    return row


def test_the_summary_of_a_hand_computed_cell():
    rows = [_row(0, True, 20.0, 10), _row(0, False, 22.0, 30), _row(0, False, 24.0, 20)]
    (cell,) = summarize_cells(rows)
    assert cell["episodes"] == 3 and cell["steps"] == 60 and cell["collisions"] == 1
    assert cell["collision_rate"] == pytest.approx(1 / 3)
    # Wilson, z = 1.96, 1 of 3: centre (1/3 + z²/6) / (1 + z²/3), half-width as below
    z = 1.96
    centre = (1 / 3 + z * z / 6) / (1 + z * z / 3)
    half = z / (1 + z * z / 3) * np.sqrt((1 / 3) * (2 / 3) / 3 + z * z / 36)
    assert cell["collision_low"] == pytest.approx(centre - half)
    assert cell["collision_high"] == pytest.approx(centre + half)
    # t interval: mean 22, s = 2, t(0.975, 2) = 4.3027
    assert cell["mean_speed"] == pytest.approx(22.0)
    assert cell["speed_low"] == pytest.approx(22.0 - 4.302653 * 2 / np.sqrt(3), rel=1e-6)
    assert cell["mean_length"] == pytest.approx(20.0)
    assert cell["intervention_rate"] == pytest.approx(0.5)


@given(st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=2, max_size=40))
def test_the_speed_interval_is_scipys_t_interval(values):
    mean, low, high = mean_interval(values)
    spread = np.std(values, ddof=1)
    assert mean == pytest.approx(np.mean(values), abs=1e-9)
    if spread == 0:
        assert low == pytest.approx(mean) and high == pytest.approx(mean)
        return
    oracle = stats.t.interval(0.95, len(values) - 1, loc=np.mean(values),
                              scale=stats.sem(values))  # fmt: skip
    assert (low, high) == pytest.approx(oracle, rel=1e-9, abs=1e-9)
    assert low <= mean <= high


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ({"episodes": 2, "envs": ["highway-fast-v0"], "policies": ["random"]},
         "'shields' is missing"),
        ({**sweep(), "shield": ["none"]}, "unknown entries ['shield']"),
        (sweep(shields=["highway-nope"]), "unknown shield 'highway-nope'"),
        (sweep(styles=["gentle"]), "a style is one of"),
        (sweep(episodes=0), "episodes must be an integer from 1"),
        (sweep(policies=["random", "random"]), "more than once"),
        (sweep(envs=[{"id": "highway-fast-v0", "config": {"vehicle_density": 2}}]),
         "did you mean 'vehicles_density'?"),
        (sweep(envs=["NoSuchEnv-v0"]), "unknown environment 'NoSuchEnv-v0'"),
        (sweep(envs=[{"id": "highway-fast-v0", "colour": "red"}]), "not ['colour']"),
        (sweep(policies=["no.such.module:policy"]), "no.such.module"),
        (sweep(shields=["integrator-obstacles"]), "is for SingleIntegratorObstacles"),
        ([1, 2], "a campaign is a mapping"),
    ],
)  # fmt: skip
def test_bad_campaign_files_are_refused_in_one_line(tmp_path, capsys, content, message):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(content))
    refused(capsys, ["campaign", str(path), "--out", str(tmp_path / "out")], message)
    assert not (tmp_path / "out" / "campaign.json").exists()


def test_misuse_of_the_command_is_refused_in_one_line(tmp_path, capsys):
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(sweep(episodes=1)))
    out = ["--out", str(tmp_path / "out")]
    refused(capsys, ["campaign", str(tmp_path / "none.yaml"), *out], "no campaign file")
    refused(capsys, ["campaign", str(path), "--address", "1.2.3.4:6379", *out], "--backend ray")
    refused(capsys, ["campaign", str(path), "--workers", "0", *out], "workers must be")
    (tmp_path / "bin.yaml").write_bytes(b"\xff\xfe")
    refused(capsys, ["campaign", str(tmp_path / "bin.yaml"), *out], "not a YAML or JSON campaign")


def test_resuming_another_campaign_is_refused(tmp_path, capsys):
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(sweep(episodes=1, policies=["random"], max_steps=1)))
    out = tmp_path / "out"
    assert main(["campaign", str(path), "--workers", "1", "--out", str(out)]) == 0
    path.write_text(yaml.safe_dump(sweep(episodes=2, policies=["random"], max_steps=1)))
    refused(capsys, ["campaign", str(path), "--out", str(out), "--resume"],
            "episodes 1 there, 2 here")  # fmt: skip
    assert main(["campaign", str(path), "--workers", "1", "--out", str(out), "--overwrite"]) == 0
    assert len(table(out)) == 8


def test_the_continuous_campaign_runs_highway_fast_as_its_policies_were_trained():
    from controllers.adversaries import HIGHWAY_CONTINUOUS

    campaign = read_campaign(SWEEP.parent / "continuous.yaml")
    assert {json.dumps(cell.env_kwargs, sort_keys=True) for cell in campaign.cells} == {
        json.dumps({"config": HIGHWAY_CONTINUOUS}, sort_keys=True)
    }


def test_the_shipped_campaign_file_reads():
    campaign = read_campaign(SWEEP)
    assert len(campaign.cells) == 2 * 3 * 3 and campaign.episodes == 20


@pytest.mark.parametrize(
    ("name", "cells"),
    [
        ("scenarios", 5 * 4 * 2),
        ("intersection", 2 * 2),
        ("continuous", 3 * 2),
        ("intersection_duration", 4 * 2),
    ],
)
def test_the_shipped_scenario_campaigns_check(name, cells):
    # every cell's env made and reset, its preset fitting and its policy loading and fitting
    campaign = read_campaign(SWEEP.parent / f"{name}.yaml")
    assert len(campaign.cells) == cells
    check_cells(campaign)


def test_ray_missing_says_what_to_install(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(sweep(episodes=1)))
    argv = ["campaign", str(path), "--backend", "ray", "--out", str(tmp_path / "out")]
    code = f"from shield.cli.main import main; raise SystemExit(main({argv!r}))"
    run = subprocess.run(python_without(["ray"], code), capture_output=True, text=True,
                         cwd=tmp_path, env=worktree_env(), timeout=300)  # fmt: skip
    assert run.returncode == 2, run.stderr
    assert len(run.stderr.strip().splitlines()) == 1 and "Traceback" not in run.stderr
    assert 'pip install -e ".[ray]"' in run.stderr
    assert os.path.exists(tmp_path) and not (tmp_path / "out" / "campaign.json").exists()
