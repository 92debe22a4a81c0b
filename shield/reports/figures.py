"""The report's plots: margins over time with interventions marked, time to collision, time in
SC and per-episode outcomes, and raw against shielded (PNG bytes, for ``report.html``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from shield.files import figure_png

from .metrics import margin_columns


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
