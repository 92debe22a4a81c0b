"""A campaign's report: ``report.md`` and ``report.html`` (one self-contained page).

It holds the campaign's plan and completion, the figures (collision rate and mean speed per cell
with their 95 % intervals; collision rate against traffic density, one line per shield and one
panel per policy, when the grid has two densities or more) and the summary table
(:mod:`~shield.campaigns.summary`). The Markdown points to the HTML for the figures.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from shield import __version__
from shield.files import figure_png
from shield.reports.document import Section, format_cell, html_page, markdown_page
from verifiers.certify.problems.coverage import wilson_interval

FIGURES = "Figures"
FILES_NOTE = (
    "`episodes.parquet` and `episodes.csv`: one row per episode with the cell's parameters and "
    "every metric; `summary.csv` and `summary.json`: this table in full; `episodes.jsonl`: the "
    "log the tables are written from."
)
SHOWN = (
    ("cell", "cell"),
    ("env", "env"),
    ("policy", "policy"),
    ("shield", "shield"),
    ("style", "style"),
    ("first_seed", "seed"),
    ("episodes", "episodes"),
    ("collision_rate", "collisions"),
    ("ego_at_fault_rate", "ego at fault"),
    ("mean_speed", "speed m/s"),
    ("intervention_rate", "interventions"),
    ("time_in_sc", "time in SC"),
    ("min_margin", "min margin"),
    ("success_rate", "success"),
    ("min_headway", "min headway s"),
    ("rss_dangerous_time", "RSS-dangerous s"),
    ("latency_median_us", "latency µs"),
)


def cell_label(row: Mapping[str, Any]) -> str:
    """A cell as the figures name it: env, policy, shield (and style), seed."""
    shield = (
        row["shield"] if row["style"] in (None, "hybrid") else f"{row['shield']}/{row['style']}"
    )
    return f"{row['env']} · {row['policy'].rpartition(':')[2]} · {shield} · s{row['first_seed']}"


def _interval(value: Any, low: Any, high: Any) -> str:
    if value is None:
        return "–"
    if low is None or high is None:
        return format_cell(value)
    return f"{value:.3g} [{low:.3g}, {high:.3g}]"


def report_sections(plan: Mapping[str, Any], summary: Sequence[Mapping[str, Any]],
                    finished: int) -> list[Section]:  # fmt: skip
    """The report's sections (see the module docstring)."""
    cells, episodes = plan["cells"], plan["episodes"]
    planned = len(cells) * episodes
    intro = [
        f"Campaign `{plan['name']}`: {len(cells)} cells of {episodes} episodes each "
        f"({planned:,} planned, at most {plan['max_steps']} steps each); "
        f"barrier-shield {__version__}.",
        f"Backend `{plan.get('backend')}`; finished {finished:,} of {planned:,} episodes."
        + ("" if finished >= planned else " **Incomplete:** `--resume` runs the rest."),
        "Collision and ego-at-fault rates are fractions of episodes with their 95 % Wilson "
        "interval in brackets; speeds the mean of the episodes' mean speeds with its 95 % "
        "Student-t interval; intervention rates and time in SC fractions of all the cell's "
        "steps; the smallest time headway over the cell's episodes and the mean time an "
        "episode spent RSS-dangerous (highway-env); the latency the median of the episodes' "
        "median decision latency.",
    ]
    header = [title for _, title in SHOWN]
    rows = []
    for row in summary:
        cells_shown = []
        for key, _ in SHOWN:
            if key == "collision_rate":
                cells_shown.append(_interval(row[key], row["collision_low"], row["collision_high"]))
            elif key == "ego_at_fault_rate":
                cells_shown.append(
                    _interval(row[key], row["ego_at_fault_low"], row["ego_at_fault_high"])
                )
            elif key == "mean_speed":
                cells_shown.append(_interval(row[key], row["speed_low"], row["speed_high"]))
            else:
                cells_shown.append(format_cell(row[key]))
        rows.append(cells_shown)
    return [
        Section(f"Campaign report: {plan['name']}", tuple(intro)),
        Section(FIGURES, ("The figures are in `report.html`.",)),
        Section("Cells", table=(header, rows)),
        Section("Files", (FILES_NOTE,)),
    ]


def render_campaign_markdown(plan: Mapping[str, Any], summary: Sequence[Mapping[str, Any]],
                             finished: int) -> str:  # fmt: skip
    """``report.md``."""
    return markdown_page(report_sections(plan, summary, finished))


def render_campaign_html(plan: Mapping[str, Any], summary: Sequence[Mapping[str, Any]],
                         finished: int) -> str:  # fmt: skip
    """``report.html``, the figures embedded."""
    return html_page(
        f"Campaign report: {plan['name']}",
        report_sections(plan, summary, finished),
        {FIGURES: lambda: campaign_figures(summary)},
    )


def campaign_figures(summary: Sequence[Mapping[str, Any]]) -> list[tuple[str, bytes]]:
    """The report's figures as ``(title, PNG bytes)``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figures = []
    labels = [cell_label(r) for r in summary]
    height = 0.9 + 0.28 * len(summary)
    fig, axes = plt.subplots(1, 2, figsize=(12, height), sharey=True, squeeze=False)
    for ax, (key, low, high, title, unit) in zip(axes[0], (
        ("collision_rate", "collision_low", "collision_high", "Collision rate (95 % Wilson)", ""),
        ("mean_speed", "speed_low", "speed_high", "Mean speed (95 % t)", "m/s"),
    ), strict=True):  # fmt: skip
        _interval_bars(ax, summary, key, low, high)
        ax.set(title=title, xlabel=unit or "fraction of episodes")
    axes[0][0].set_yticks(range(len(labels)), labels, fontsize=8)
    axes[0][0].invert_yaxis()
    fig.tight_layout()
    figures.append(("collision rate and mean speed per cell", figure_png(fig)))
    densities = {r["density"] for r in summary if r["density"] is not None}
    if len(densities) >= 2:
        figures.append(("collision rate against traffic density", _density_figure(summary, plt)))
    return figures


def _interval_bars(ax, summary: Sequence[Mapping[str, Any]], key: str, low: str, high: str) -> None:
    for y, row in enumerate(summary):
        value = row[key]
        if value is None:
            continue
        below = value - row[low] if row[low] is not None else 0.0
        above = row[high] - value if row[high] is not None else 0.0
        color = "tab:grey" if row["shield"] == "none" else "tab:blue"
        ax.errorbar(value, y, xerr=[[below], [above]], fmt="o", color=color, capsize=3, ms=4)
    ax.grid(axis="x", alpha=0.3)


def _density_figure(summary: Sequence[Mapping[str, Any]], plt) -> bytes:
    policies = sorted({r["policy"] for r in summary})
    fig, axes = plt.subplots(1, len(policies), figsize=(4.5 * len(policies), 3.4), squeeze=False,
                             sharey=True)  # fmt: skip
    for ax, policy in zip(axes[0], policies, strict=True):
        counts: dict[str, dict[float, list[int]]] = {}  # shield -> density -> [hits, episodes]
        for row in summary:
            if row["policy"] == policy and row["density"] is not None:
                name = row["shield"] if row["style"] in (None, "hybrid") else (
                    f"{row['shield']}/{row['style']}")  # fmt: skip
                pooled = counts.setdefault(name, {}).setdefault(row["density"], [0, 0])
                pooled[0] += row["collisions"]
                pooled[1] += row["episodes"]
        span = max(max(d) for d in counts.values()) - min(min(d) for d in counts.values())
        for k, (name, by_density) in enumerate(sorted(counts.items())):
            dodge = (k - (len(counts) - 1) / 2) * 0.015 * (span or 1.0)  # overlapping bars apart
            x = [d + dodge for d in sorted(by_density)]
            y = [by_density[d][0] / by_density[d][1] for d in sorted(by_density)]
            intervals = [wilson_interval(*by_density[d]) for d in sorted(by_density)]
            below = [v - low for v, (low, _) in zip(y, intervals, strict=True)]
            above = [high - v for v, (_, high) in zip(y, intervals, strict=True)]
            ax.errorbar(x, y, yerr=[below, above], fmt="o-", capsize=3, label=name)
        ax.set(title=policy.rpartition(":")[2], xlabel="vehicles_density")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0][0].set_ylabel("collision rate")
    fig.suptitle(
        "Collision rate against traffic density (95 % Wilson; the cells of a shield, "
        "policy and density pooled)"
    )
    fig.tight_layout()
    return figure_png(fig)
