"""The safety-violation report of an evaluation: ``report.json``, ``report.md``, ``report.html``.

``report.json`` (schema ``barrier-shield/report``, version 1)::

    {
      "schema": "barrier-shield/report", "version": 1, "generator": "barrier-shield X.Y.Z",
      "config": {...},                  # the run's configuration (config.json's "config")
      "runs": ["raw", "shielded"],      # the runs present
      "summary": {run: {...}},          # shield.reports.metrics.summarize, per run
      "episodes": {run: [{"episode", "seed", "outcome", <shield.reports.metrics.EPISODE_METRICS>}]},
      "violations": [{"run", "episode", "step", "last_step", "constraint", "margin",
                      "worst_step", "executed_margin", "state", "proposed", "executed",
                      "prevented"}],    # shield.reports.metrics.violation_events, every run
      "evidence": [{"problem", "method", "certified", "validated", "alpha", "epsilon",
                    "conditions", "boxes", "recheck", "seconds"}],  # the shield's certificates
      "comparison": {metric: {"raw": x, "shielded": y}}   # when both runs are present
    }

Margins are in each constraint's own units, ``>= 0`` safe; ``null`` where not measured.
Everything but the latencies is reproducible from the seed. ``report.md`` holds the same
summary and events as tables; ``report.html`` is one self-contained file with the plots
embedded (margins over time with interventions marked, time in SC, per-episode outcomes, raw
against shielded). All three are written atomically; :func:`write_reports` renders them again
from the JSONL logs alone.
"""

from __future__ import annotations

import base64
import html
import json
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from shield import __version__
from shield.evaluation.recorder import json_safe, read_episodes
from shield.evaluation.runner import RUNS
from shield.files import atomic_write, figure_png

from .metrics import episode_metrics, margin_columns, summarize, violation_events

COMPARED = (
    "collision_rate",
    "mean_speed",
    "mean_reward",
    "reward_std",
    "mean_length",
    "mean_distance",
    "intervention_rate",
    "time_in_sc",
    "min_margin",
    "success_rate",
    "action_change_rate",
    "mean_lane_changes",
)
SHOWN_EVENTS = 200


def load_runs(out_dir: str | Path) -> tuple[dict, dict[str, list[dict]]]:
    """The configuration and the episode records by run, read from an evaluation folder.

    Raises:
        FileNotFoundError: when the folder holds no ``<run>.jsonl`` log.
    """
    out = Path(out_dir)
    config_path = out / "config.json"
    config = json.loads(config_path.read_text()) if config_path.exists() else {}
    runs = {}
    for run in RUNS:
        path = out / f"{run}.jsonl"
        records = read_episodes(path) if path.exists() else []
        if records:  # a run killed before its first episode ended has nothing to report
            runs[run] = sorted(records, key=lambda r: r["episode"])
    if not runs:
        raise FileNotFoundError(
            f"{out} holds no finished episode ({', '.join(f'{r}.jsonl' for r in RUNS)}); "
            "run `shield eval ... --out DIR` first"
        )
    return config, runs


def build_report(config: Mapping[str, Any], runs: Mapping[str, list[dict]]) -> dict:
    """The report as data (see the module docstring for its schema)."""
    summary, episodes, violations = {}, {}, []
    for run, records in runs.items():
        seconds = next((r["summary"].get("step_seconds") for r in records), None)
        summary[run] = summarize(records, seconds)
        episodes[run] = [
            {
                "episode": r["episode"],
                "seed": r["seed"],
                "outcome": r["summary"].get("outcome") or "unknown",
                **episode_metrics(r, seconds),
            }
            for r in records
        ]
        violations += [{"run": run, **event} for r in records for event in violation_events(r)]
    report = {
        "schema": "barrier-shield/report",
        "version": 1,
        "generator": f"barrier-shield {__version__}",
        "config": dict(config.get("config", config)),
        "runs": list(runs),
        "summary": summary,
        "episodes": episodes,
        "violations": violations,
        "evidence": list(config.get("evidence", [])),
    }
    if {"raw", "shielded"} <= set(runs):
        report["comparison"] = {
            key: {run: summary[run][key] for run in ("raw", "shielded")} for key in COMPARED
        }
    return json_safe(report)


def format_cell(value: Any) -> str:
    """A value for a table: ``–`` for None, yes/no, four significant digits."""
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _summary_rows(report: Mapping[str, Any]) -> tuple[list[str], list[list[str]]]:
    runs = report["runs"]
    keys = list(next(iter(report["summary"].values())))
    rows = [[key] + [format_cell(report["summary"][run][key]) for run in runs] for key in keys]
    return ["metric", *runs], rows


def render_markdown(report: Mapping[str, Any]) -> str:
    """``report.md``: configuration, summary per run, outcomes, and the violation events."""
    config = report["config"]
    lines = [
        "# Safety-violation report",
        "",
        f"Environment `{config.get('env_id')}`, policy `{config.get('policy')}`, "
        f"{config.get('episodes')} episodes per run from seed {config.get('seed')}, "
        f"preset `{config.get('preset') or 'automatic'}`, style `{config.get('style')}`.",
        "",
        "## Summary",
        "",
    ]
    header, rows = _summary_rows(report)
    lines += _markdown_table(header, rows)
    lines += ["", "## Outcomes", ""]
    outcome_rows = []
    for run in report["runs"]:
        counts = Counter(e["outcome"] for e in report["episodes"][run])
        outcome_rows.append([run, ", ".join(f"{k}: {v}" for k, v in sorted(counts.items()))])
    lines += _markdown_table(["run", "episodes by outcome"], outcome_rows)
    if report.get("evidence"):
        lines += ["", "## Certificates", "", "The certified barriers the monitors rest on.", ""]
        lines += _markdown_table(*_evidence_rows(report["evidence"]))
    events = report["violations"]
    lines += ["", f"## Violation events ({len(events)})", ""]
    if events:
        lines += [
            "A run of consecutive steps in which a constraint's margin was negative, in the "
            "proposal or in the executed action; *prevented* means the executed action kept "
            "the constraint at every step of it.",
            "",
        ]
        lines += _markdown_table(*_event_rows(events[:SHOWN_EVENTS]))
        if len(events) > SHOWN_EVENTS:
            lines += ["", f"({len(events) - SHOWN_EVENTS} more in report.json.)"]
    else:
        lines.append("None.")
    return "\n".join(lines) + "\n"


def _evidence_rows(evidence: Sequence[Mapping[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """One row per certificate the shield rests on."""
    header = ["problem", "method", "certified", "validated", "alpha (1/s)", "epsilon",
              "conditions", "boxes", "re-check", "seconds"]  # fmt: skip
    rows = []
    for item in evidence:
        recheck = item.get("recheck") or {}
        checked = (f"{sum(recheck['violations'].values())} violations in "
                   f"{recheck['samples']} samples per condition") if recheck else "–"  # fmt: skip
        conditions = ", ".join(f"{k}: {v}" for k, v in item.get("conditions", {}).items())
        rows.append([str(item.get("problem")), str(item.get("method")),
                     format_cell(item.get("certified")), format_cell(item.get("validated")),
                     format_cell(item.get("alpha")), format_cell(item.get("epsilon")), conditions,
                     format_cell(item.get("boxes")), checked,
                     format_cell(item.get("seconds"))])  # fmt: skip
    return header, rows


def _event_rows(events: Sequence[Mapping[str, Any]]) -> tuple[list[str], list[list[str]]]:
    header = ["run", "episode", "steps", "constraint", "worst margin", "executed", "prevented"]
    rows = [
        [
            e["run"],
            str(e["episode"]),
            f"{e['step']}–{e['last_step']}",
            e["constraint"],
            format_cell(e["margin"]),
            format_cell(e["executed_margin"]),
            format_cell(e["prevented"]),
        ]
        for e in events
    ]
    return header, rows


def _markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(row) + " |" for row in rows]


def _html_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in rows
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _image(png: bytes, alt: str) -> str:
    data = base64.b64encode(png).decode("ascii")
    return f'<figure><img alt="{html.escape(alt)}" src="data:image/png;base64,{data}"></figure>'


def render_html(report: Mapping[str, Any], runs: Mapping[str, list[dict]]) -> str:
    """``report.html``: the markdown's content as HTML, with the plots embedded."""
    config = report["config"]
    header, rows = _summary_rows(report)
    events = report["violations"]
    episode_header = ["run", "episode", "seed", "outcome", "length", "reward", "interventions"]
    episode_rows = [
        [
            run,
            str(e["episode"]),
            str(e["seed"]),
            str(e["outcome"]),
            str(e["length"]),
            format_cell(e["reward"]),
            format_cell(e["intervention_rate"]),
        ]
        for run in report["runs"]
        for e in report["episodes"][run]
    ]
    plots = "".join(_image(png, alt) for alt, png in report_figures(report, runs))
    certificates = ""
    if report.get("evidence"):
        certificates = f"<h2>Certificates</h2>{_html_table(*_evidence_rows(report['evidence']))}"
    style = (
        "body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;color:#222}"
        "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;"
        "padding:3px 8px;text-align:right}th{background:#f3f3f3}img{max-width:100%}"
    )
    return (
        "<!doctype html><html><head><meta charset='utf-8'><title>Safety-violation report"
        f"</title><style>{style}</style></head><body><h1>Safety-violation report</h1>"
        f"<p>Environment <code>{html.escape(str(config.get('env_id')))}</code>, policy "
        f"<code>{html.escape(str(config.get('policy')))}</code>, {config.get('episodes')} "
        f"episodes per run from seed {config.get('seed')}; {html.escape(report['generator'])}."
        f"</p><h2>Summary</h2>{_html_table(header, rows)}{certificates}<h2>Plots</h2>{plots}"
        f"<h2>Violation events ({len(events)})</h2>"
        f"{_html_table(*_event_rows(events[:SHOWN_EVENTS])) if events else '<p>None.</p>'}"
        f"<details><summary>Episodes</summary>{_html_table(episode_header, episode_rows)}"
        "</details></body></html>\n"
    )


def _worst_episode(records: Sequence[dict]) -> dict:
    """The episode whose proposals came closest to (or furthest past) a constraint."""

    def lowest(record: dict) -> float:
        values = [v for col in margin_columns(record["columns"], "margins.").values() for v in col]
        numbers = [v for v in values if v is not None]
        return min(numbers) if numbers else float("inf")

    return min(records, key=lowest)


TTC_SHOWN = 10.0  # s, the time-to-collision plot's cap


def report_figures(
    report: Mapping[str, Any], runs: Mapping[str, list[dict]]
) -> list[tuple[str, bytes]]:
    """The report's plots as ``(title, PNG bytes)``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figures = []
    names = list(runs)
    worst = _worst_episode(runs[names[-1]])
    fig, axes = plt.subplots(1, len(names), figsize=(6 * len(names), 3.6), squeeze=False)
    for ax, run in zip(axes[0], names, strict=True):
        record = next((r for r in runs[run] if r["episode"] == worst["episode"]), None)
        if record is None:
            continue
        _plot_margins(ax, record, run)
    fig.suptitle(f"Margins over time, episode {worst['episode']} (the closest call)")
    fig.tight_layout()
    figures.append(("margins over time with interventions marked", figure_png(fig)))

    if any("ttc" in r["columns"] for run in names for r in runs[run]):
        fig, ax = plt.subplots(figsize=(7, 3.2))
        for run in names:
            record = next((r for r in runs[run] if r["episode"] == worst["episode"]), None)
            if record is not None and "ttc" in record["columns"]:
                ttc = [TTC_SHOWN if v is None else min(float(v), TTC_SHOWN)
                       for v in record["columns"]["ttc"]]  # fmt: skip
                ax.plot(range(len(ttc)), ttc, "o-", ms=3, label=run)
        ax.set(xlabel="step", ylabel="s", ylim=(0, TTC_SHOWN * 1.05),
               title=f"Time to collision, episode {worst['episode']} (capped at "
                     f"{TTC_SHOWN:g} s; not closing in counts as the cap)")  # fmt: skip
        ax.legend(fontsize=8)
        fig.tight_layout()
        figures.append(("time to collision over time", figure_png(fig)))

    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 3.4))
    for run in names:
        series = [e["time_in_sc"] for e in report["episodes"][run]]
        left.plot([e["episode"] for e in report["episodes"][run]], series, "o-", label=run, ms=3)
    left.set(xlabel="episode", ylabel="fraction of steps", title="Time in SC per episode")
    left.legend(fontsize=8)
    outcomes = sorted({e["outcome"] for run in names for e in report["episodes"][run]})
    bottoms = [0] * len(names)
    for outcome in outcomes:
        counts = [sum(e["outcome"] == outcome for e in report["episodes"][r]) for r in names]
        right.bar(names, counts, bottom=bottoms, label=outcome)
        bottoms = [b + c for b, c in zip(bottoms, counts, strict=True)]
    right.set(ylabel="episodes", title="Per-episode outcomes")
    right.legend(fontsize=8)
    fig.tight_layout()
    figures.append(("time in SC and per-episode outcomes", figure_png(fig)))

    if "comparison" in report:
        shown = [k for k, v in report["comparison"].items() if None not in v.values()]
        columns = min(6, len(shown))
        rows = -(-len(shown) // columns)
        fig, axes = plt.subplots(rows, columns, figsize=(2.0 * columns, 2.6 * rows), squeeze=False)
        for ax in axes.flat[len(shown) :]:
            ax.set_visible(False)
        for ax, key in zip(axes.flat, shown, strict=False):
            values = report["comparison"][key]
            ax.bar(list(values), list(values.values()), color=["tab:red", "tab:green"])
            ax.set_title(key.replace("_", " "), fontsize=8)
            ax.tick_params(labelsize=7)
        fig.suptitle("Raw against shielded")
        fig.tight_layout()
        figures.append(("raw against shielded", figure_png(fig)))
    return figures


def _plot_margins(ax, record: dict, run: str, shown: int = 4) -> None:
    """Executed margins (solid) and proposed margins (dashed) of the lowest constraints, with
    intervention steps (orange) and SC steps (grey) shaded."""
    columns = record["columns"]
    proposed = margin_columns(columns, "margins.")
    executed = margin_columns(columns, "executed_margins.")

    def lowest(name: str) -> float:
        numbers = [v for v in proposed.get(name, []) if v is not None]
        return min(numbers) if numbers else float("inf")

    steps = list(range(int(record.get("steps", 0))))
    for name in sorted(proposed, key=lowest)[:shown]:
        line = ax.plot(steps, _nan(executed.get(name, [])), label=f"{name}")[0]
        ax.plot(steps, _nan(proposed[name]), "--", color=line.get_color(), lw=0.8)
    ax.axhline(0.0, color="k", lw=0.8)
    for key, color, label in (("intervened", "tab:orange", "intervened"), ("mode", "grey", "SC")):
        flags = [(v == "SC") if key == "mode" else bool(v) for v in columns.get(key, [])]
        for t, flag in enumerate(flags):
            if flag:
                ax.axvspan(t - 0.5, t + 0.5, color=color, alpha=0.18, lw=0, label=label)
                label = None
    ax.set(xlabel="step", ylabel="margin (>= 0 safe)", title=f"{run} (dashed: proposed)")
    if not proposed:
        ax.text(0.5, 0.5, "no margins recorded (no shield preset)", ha="center",
                transform=ax.transAxes)  # fmt: skip
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="best")


def _nan(values: Sequence[Any]) -> list[float]:
    return [float("nan") if v is None else float(v) for v in values]


def write_reports(out_dir: str | Path) -> dict:
    """Render ``report.json``, ``report.md`` and ``report.html`` into ``out_dir`` from its logs;
    returns the report."""
    out = Path(out_dir)
    config, runs = load_runs(out)
    report = build_report(config, runs)
    atomic_write(out / "report.json", json.dumps(report, indent=1, allow_nan=False))
    atomic_write(out / "report.md", render_markdown(report))
    atomic_write(out / "report.html", render_html(report, runs))
    return report
