"""The report's content, once, rendered twice: ``report.md`` and ``report.html`` say the same.

:func:`sections` turns a report (:mod:`shield.reports.report`) into titled sections of
sentences and tables; :func:`render_markdown` and :func:`render_html` lay them out. Sentences
use two marks of Markdown, ```code``` and ``*emphasis*``, which the HTML renders as ``<code>``
and ``<em>``. The plots are the one difference: the HTML embeds them where the markdown points
to ``report.html``.
"""

from __future__ import annotations

import base64
import html
import json
import re
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from .figures import report_figures
from .metrics import MARGIN_TOLERANCE

SHOWN_EVENTS = 200
SHOWN_FAULT_REASONS = 20  # per run
PLOTS = "Plots"


@dataclass(frozen=True)
class Section:
    """A titled part of the report: sentences, then a table (header, rows), then sentences.
    ``folded``: a long table the HTML shows folded (``<details>``)."""

    title: str
    before: tuple[str, ...] = ()
    table: tuple[list[str], list[list[str]]] | None = None
    after: tuple[str, ...] = ()
    folded: bool = False


def format_cell(value: Any) -> str:
    """A value for a table: ``–`` for None, yes/no, four significant digits."""
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def preset_label(report: Mapping[str, Any]) -> str:
    """The preset as the report names it: ``automatic: NAME`` when it was chosen from the
    environment, ``NAME`` when it was asked for, ``none`` without a shield."""
    asked, used = report["config"].get("preset"), report.get("preset")
    if asked:
        return str(asked)
    if used:
        return f"automatic: {used}"
    return "automatic" if "shielded" in report["runs"] else "none"


def sections(report: Mapping[str, Any]) -> list[Section]:
    """The report's sections, in order (see the module docstring)."""
    config = report["config"]
    intro = [
        f"Environment `{config.get('env_id')}`, policy `{config.get('policy')}`, "
        f"{config.get('episodes')} episodes per run from seed {config.get('seed')}, "
        f"preset `{preset_label(report)}`, style `{config.get('style')}`; "
        f"{report['generator']}."
    ]
    if config.get("env_kwargs"):
        intro.append(
            f"Environment configuration (`gymnasium.make` arguments): "
            f"`{json.dumps(config['env_kwargs'], sort_keys=True)}`."
        )
    completion = report.get("completion", {})
    if not completion.get("complete", True):
        intro.append(
            f"**Incomplete:** finished {completion['finished']} of {completion['planned']} "
            "planned episodes (the run was interrupted or killed); the same `shield eval` "
            "command with `--resume` runs the rest."
        )
    intro += [
        f"`{cut['file']}` line {cut['line']} was cut short (the run was killed while writing "
        "it): that episode is left out of this report."
        for cut in report.get("cut_lines", [])
    ]
    parts = [Section("Safety-violation report", tuple(intro))]
    parts.append(Section("Summary", table=_summary_rows(report), after=_margin_notes(report)))
    parts.append(Section("Outcomes", table=_outcome_rows(report)))
    faults = report.get("faults", {})
    if any(faults.values()):
        parts.append(
            Section(
                "Faults",
                (
                    "Steps in which the policy, the state, the shield or the environment failed, "
                    "by reason. In the shielded run the safety controller acted at each; the raw "
                    "run executes the policy's proposal regardless, and ends the episode where "
                    "the policy raised.",
                ),
                _fault_rows(faults),
            )
        )
    if report.get("evidence"):
        parts.append(
            Section(
                "Certificates",
                ("The certified barriers the monitors rest on.",),
                _evidence_rows(report["evidence"]),
            )
        )
    parts.append(Section(PLOTS, ("The plots are in `report.html`.",)))
    parts.append(_events_section(report["violations"]))
    parts.append(Section("Episodes", table=_episode_rows(report), folded=True))
    return parts


def _summary_rows(report: Mapping[str, Any]) -> tuple[list[str], list[list[str]]]:
    runs = report["runs"]
    keys = list(next(iter(report["summary"].values())))
    rows = [[key] + [format_cell(report["summary"][run][key]) for run in runs] for key in keys]
    return ["metric", *runs], rows


def _margin_notes(report: Mapping[str, Any]) -> tuple[str, ...]:
    """A sentence on a shielded run whose smallest executed margin is negative (beyond round-off,
    :data:`~.metrics.MARGIN_TOLERANCE`) although nothing collided."""
    shielded = report["summary"].get("shielded")
    if not shielded or shielded["min_margin"] is None:
        return ()
    if shielded["min_margin"] >= -MARGIN_TOLERANCE:
        return ()
    if shielded["collisions"]:
        return ()
    return (
        f"The shielded run's *min_margin* is negative ({format_cell(shielded['min_margin'])}) "
        "with no collision: at some step the executed action left a safety rule broken "
        "(a margin is kept with room to spare before contact: an RSS distance assumes the "
        "others' worst case, a barrier holds a reserve), because no action kept every margin "
        "there (the safety controller acted) or a fault left it unknown; see the violation "
        "events below.",
    )


def _outcome_rows(report: Mapping[str, Any]) -> tuple[list[str], list[list[str]]]:
    rows = []
    for run in report["runs"]:
        counts = Counter(e["outcome"] for e in report["episodes"][run])
        rows.append([run, ", ".join(f"{k}: {v}" for k, v in sorted(counts.items()))])
    return ["run", "episodes by outcome"], rows


def _fault_rows(faults: Mapping[str, Mapping[str, int]]) -> tuple[list[str], list[list[str]]]:
    rows = []
    for run, reasons in faults.items():
        items = list(reasons.items())
        rows += [[run, reason, str(steps)] for reason, steps in items[:SHOWN_FAULT_REASONS]]
        if len(items) > SHOWN_FAULT_REASONS:
            rest = sum(steps for _, steps in items[SHOWN_FAULT_REASONS:])
            rows.append([run, f"({len(items) - SHOWN_FAULT_REASONS} other reasons)", str(rest)])
    return ["run", "reason", "steps"], rows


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


def _events_section(events: Sequence[Mapping[str, Any]]) -> Section:
    title = f"Violation events ({len(events)})"
    if not events:
        return Section(title, ("None.",))
    before = [
        "A run of consecutive steps in which a constraint's margin was negative, in the "
        "proposal or in the executed action; *prevented* means the executed action kept the "
        "constraint at every step of it."
    ]
    if not all(e["prevented"] for e in events):
        before.append(
            "An event *not prevented* is one in which the executed action itself broke the "
            "constraint (or its margin is unknown) at some step: every event of the raw run, "
            "whose proposals are executed unchecked; in the shielded run, a step where no action "
            "kept the constraint and the safety controller acted, or a fault. A collision is "
            "never counted as prevented."
        )
    after = ()
    if len(events) > SHOWN_EVENTS:
        after = (f"({len(events) - SHOWN_EVENTS} more in `report.json`.)",)
    return Section(title, tuple(before), _event_rows(events[:SHOWN_EVENTS]), after)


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


def _episode_rows(report: Mapping[str, Any]) -> tuple[list[str], list[list[str]]]:
    header = ["run", "episode", "seed", "outcome", "length", "reward", "interventions", "faults"]
    rows = [
        [
            run,
            str(e["episode"]),
            str(e["seed"]),
            str(e["outcome"]),
            str(e["length"]),
            format_cell(e["reward"]),
            format_cell(e["intervention_rate"]),
            str(e["faults"]),
        ]
        for run in report["runs"]
        for e in report["episodes"][run]
    ]
    return header, rows


def render_markdown(report: Mapping[str, Any]) -> str:
    """``report.md``: the sections, the first as the title."""
    return markdown_page(sections(report))


def markdown_page(parts: Sequence[Section]) -> str:
    """Sections as one Markdown document, the first one's title as the document's."""
    lines: list[str] = []
    for number, section in enumerate(parts):
        lines += [f"{'#' if number == 0 else '##'} {section.title}", ""]
        for paragraph in section.before:
            lines += [paragraph, ""]
        if section.table is not None:
            lines += [*_markdown_table(*section.table), ""]
        for paragraph in section.after:
            lines += [paragraph, ""]
    return "\n".join(lines).rstrip() + "\n"


def _markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    def cell(text: str) -> str:
        return text.replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]


def render_html(report: Mapping[str, Any], runs: Mapping[str, list[dict]]) -> str:
    """``report.html``: the sections as one self-contained page, with the plots embedded."""
    return html_page("Safety-violation report", sections(report),
                     {PLOTS: lambda: report_figures(report, runs)})  # fmt: skip


def html_page(
    title: str,
    parts: Sequence[Section],
    figures: Mapping[str, Callable[[], Sequence[tuple[str, bytes]]]] | None = None,
) -> str:
    """Sections as one self-contained HTML page. A section whose title is a key of ``figures``
    shows the plots that its function makes (``(alt text, PNG bytes)``, embedded) in place of
    its sentences and table."""
    style = (
        "body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;color:#222}"
        "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;"
        "padding:3px 8px;text-align:right}th{background:#f3f3f3}img{max-width:100%}"
    )
    figures = figures or {}
    body = []
    for number, section in enumerate(parts):
        level = 1 if number == 0 else 2
        body.append(f"<h{level}>{html.escape(section.title)}</h{level}>")
        if section.title in figures:
            body += [_image(png, alt) for alt, png in figures[section.title]()]
            continue
        body += [f"<p>{_inline(p)}</p>" for p in section.before]
        if section.table is not None:
            table = _html_table(*section.table)
            body.append(f"<details><summary>show</summary>{table}</details>" if section.folded
                        else table)  # fmt: skip
        body += [f"<p>{_inline(p)}</p>" for p in section.after]
    return (
        f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
        f"</title><style>{style}</style></head><body>{''.join(body)}</body></html>\n"
    )


def _inline(text: str) -> str:
    """A sentence's marks as HTML: `code` (its content as it is), **strong** and *emphasis*
    outside it; everything escaped."""
    parts = []
    for number, part in enumerate(text.split("`")):
        escaped = html.escape(part)
        if number % 2:
            parts.append(f"<code>{escaped}</code>")
            continue
        escaped = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", escaped)
        parts.append(re.sub(r"\*([^*]+)\*", r"<em>\1</em>", escaped))
    return "".join(parts)


def _html_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in rows
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _image(png: bytes, alt: str) -> str:
    data = base64.b64encode(png).decode("ascii")
    return f'<figure><img alt="{html.escape(alt)}" src="data:image/png;base64,{data}"></figure>'
