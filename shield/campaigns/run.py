"""Running a campaign: the folder prepared, every cell checked before any episode, the episodes
run on a backend and logged as they finish, and the tables and report written from the log.

A resumed campaign (``reuse="resume"``, the same campaign file) skips the episodes its log
holds; since every episode's row depends only on its cell and seed, the tables of a campaign
killed and resumed are those of an uninterrupted one (latencies aside).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from controllers.policies import load_policy
from shield.evaluation.environments import make_env
from shield.evaluation.folder import Reuse, prepare, read_config, remove
from shield.evaluation.recorder import EpisodeRecorder
from shield.evaluation.runner import check_policy_fits
from shield.files import atomic_write
from shield.presets.registry import chosen_preset

from .backends import Backend, plan_tasks
from .plan import AUTOMATIC, NO_SHIELD, Campaign
from .report import render_campaign_html, render_campaign_markdown
from .results import (
    FILES,
    LOG,
    PLAN,
    csv_text,
    finished_rows,
    plan_differences,
    write_episode_tables,
)
from .summary import SUMMARY_COLUMNS, summarize_cells


def check_cells(campaign: Campaign) -> None:
    """Check every cell before any episode runs: each environment is made (with its
    configuration) and reset, each shield's preset fits its environment, each policy loads and
    fits it. Builds no shield.

    Raises:
        ValueError: naming the cell's environment, policy or shield and what is wrong.
    """
    by_env: dict[str, list] = {}
    for cell in campaign.cells:
        by_env.setdefault(json.dumps([cell.env_id, cell.env_kwargs], sort_keys=True), []).append(
            cell
        )
    for cells in by_env.values():
        first = cells[0]
        env = make_env(first.env_id, **first.env_kwargs)
        try:
            for shield in dict.fromkeys(c.shield for c in cells):
                if shield != NO_SHIELD:
                    chosen_preset(env, None if shield == AUTOMATIC else shield)
            for cell in {c.policy: c for c in cells}.values():
                config = campaign.config(cell)
                policy = load_policy(cell.policy, env.action_space, cell.seed)
                check_policy_fits(config, env, policy)
        except ValueError as exc:
            raise ValueError(f"env {first.env!r}: {exc}") from exc
        finally:
            env.close()


def run_campaign(
    campaign: Campaign,
    out: str | Path,
    backend: Backend,
    reuse: Reuse = "refuse",
    on_start: Callable[[int, int], None] | None = None,
    on_rows: Callable[[list[dict]], None] | None = None,
) -> list[dict]:
    """Run the campaign into ``out``; returns its summary (one row per cell).

    ``reuse`` says what to do with a folder that holds a previous campaign (``refuse``,
    ``resume`` the same campaign, ``overwrite``; see :func:`shield.evaluation.folder.prepare`).
    ``on_start(planned, finished)`` is called once the cells are checked, ``on_rows(rows)`` as
    each task's rows are logged. On an interruption or an error the backend's workers stop, the
    finished episodes stay in the log, and the exception propagates (:func:`write_outputs`
    then writes the tables of what finished).

    Raises:
        ValueError: a folder that cannot be used, or a cell that cannot run (see
            :func:`check_cells`).
    """
    out = Path(out)
    written = {"campaign": campaign.as_dict()}
    replaced = prepare(out, written, reuse, files=FILES, config=PLAN, differences=plan_differences)
    check_cells(campaign)
    remove(replaced)
    done = (
        finished_rows(out, len(campaign.cells), campaign.episodes)[0] if reuse == "resume" else []
    )
    atomic_write(out / PLAN, json.dumps({**written, "backend": backend.name}, indent=1))
    finished = {(row["cell"], row["episode"]) for row in done}
    tasks = plan_tasks(
        backend, campaign.cells, campaign.episodes, campaign.max_steps,
        lambda cell: [i for i in range(campaign.episodes) if (cell.index, i) not in finished],
    )  # fmt: skip
    if on_start is not None:
        on_start(len(campaign.cells) * campaign.episodes, len(finished))
    with EpisodeRecorder(out / LOG) as log:

        def collect(rows: list[dict]) -> None:
            for row in rows:
                log.write(row)
            if on_rows is not None:
                on_rows(rows)

        backend.run(tasks, collect)
    return write_outputs(out)


def write_outputs(out: str | Path) -> list[dict]:
    """Write the tables, the summary and the report of the campaign folder ``out`` from its log
    (atomically); returns the summary.

    Raises:
        FileNotFoundError: the folder holds no campaign, or no finished episode.
        ValueError: its plan or log is not what ``shield campaign`` writes.
    """
    out = Path(out)
    stored = read_config(out, PLAN)
    plan = stored.get("campaign")
    if not isinstance(plan, dict) or not isinstance(plan.get("cells"), list):
        raise FileNotFoundError(f"{out} holds no {PLAN} of shield campaign")
    rows, _ = finished_rows(out, len(plan["cells"]), plan["episodes"])
    if not rows:
        raise FileNotFoundError(f"{out} holds no finished episode of its campaign")
    summary = summarize_cells(rows)
    write_episode_tables(out, rows)
    atomic_write(out / "summary.csv", csv_text(summary, list(SUMMARY_COLUMNS)))
    atomic_write(out / "summary.json", json.dumps(summary, indent=1))
    shown = {**plan, "backend": stored.get("backend")}
    atomic_write(out / "report.md", render_campaign_markdown(shown, summary, len(rows)))
    atomic_write(out / "report.html", render_campaign_html(shown, summary, len(rows)))
    return summary
