"""The report as JUnit XML, for CI servers: one test suite per run, one test case per episode
and safety criterion, and which criteria a run failed (for ``--fail-on``).

Criteria, per episode (:data:`CRITERIA`):

- ``no collision``: the episode did not collide;
- ``no ego-at-fault collision``: no collision was attributed to the ego (an episode whose
  environment attributes none passes it);
- ``RSS-dangerous time at most T s``: the time spent in an RSS-dangerous situation
  (``rss_dangerous_time``) is at most the threshold ``T`` (an environment without the measure
  passes it);
- ``no fault``: no step of the episode faulted (the policy, the state, the shield or the
  environment failed).

The document is ``<testsuites>`` with one ``<testsuite name="raw|shielded">`` per run (its
``tests``, ``failures``, ``errors`` = 0, ``skipped`` = 0, and ``time`` = 0: an episode's wall
time is not recorded, and its simulated time is no test's duration);
each ``<testcase classname="barrier_shield.RUN" name="episode E (seed S): CRITERION">`` holds a
``<failure message=... type=...>`` when the criterion failed. The suite's ``<properties>``
carry the configuration (environment, policy, preset, style, seed, episodes).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable, Mapping
from typing import Any

CRITERIA = (
    "no collision",
    "no ego-at-fault collision",
    "RSS-dangerous time at most {limit:g} s",
    "no fault",
)  # the test cases' names; {limit} is the threshold
FAIL_ON = ("collision", "violation")


def _verdicts(episode: Mapping[str, Any], rss_limit_s: float) -> list[tuple[str, str, str]]:
    """``(criterion, failure type, message)`` per criterion; an empty type when it passed."""
    dangerous = episode.get("rss_dangerous_time")
    at_fault = episode.get("ego_at_fault")
    return [
        (CRITERIA[0], "collision" if episode["collision"] else "",
         f"collided ({episode.get('outcome')})"),
        (CRITERIA[1], "ego_at_fault" if at_fault else "",
         "a collision attributed to the ego"),
        (CRITERIA[2].format(limit=rss_limit_s),
         "rss_dangerous" if dangerous is not None and dangerous > rss_limit_s else "",
         f"{dangerous} s RSS-dangerous, more than {rss_limit_s:g} s"),
        (CRITERIA[3], "fault" if episode.get("faults") else "",
         f"{episode.get('faults')} steps faulted"),
    ]  # fmt: skip


def junit_xml(report: Mapping[str, Any], rss_limit_s: float = 0.0) -> str:
    """The report (:mod:`~shield.reports.report`) as a JUnit XML document (see the module
    docstring); ``rss_limit_s``: the RSS-dangerous time an episode may spend (s)."""
    config = report["config"]
    root = ET.Element("testsuites", name=f"barrier-shield: {config.get('env_id')}")
    totals = {"tests": 0, "failures": 0}
    for run in report["runs"]:
        episodes = report["episodes"][run]
        suite = ET.SubElement(root, "testsuite", name=run)
        properties = ET.SubElement(suite, "properties")
        for key in ("env_id", "policy", "seed", "episodes", "style", "max_steps"):
            ET.SubElement(properties, "property", name=key, value=str(config.get(key)))
        ET.SubElement(properties, "property", name="preset", value=str(report.get("preset")))
        tests = failures = 0
        for episode in episodes:
            for criterion, kind, message in _verdicts(episode, rss_limit_s):
                case = ET.SubElement(
                    suite, "testcase", classname=f"barrier_shield.{run}",
                    name=f"episode {episode['episode']} (seed {episode['seed']}): {criterion}",
                    time="0",
                )  # fmt: skip
                tests += 1
                if kind:
                    failures += 1
                    ET.SubElement(case, "failure", message=message, type=kind).text = message
        suite.set("tests", str(tests))
        suite.set("failures", str(failures))
        suite.set("errors", "0")
        suite.set("skipped", "0")
        suite.set("time", "0")
        totals["tests"] += tests
        totals["failures"] += failures
    root.set("tests", str(totals["tests"]))
    root.set("failures", str(totals["failures"]))
    root.set("errors", "0")
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, "unicode") + "\n"


def failed(report: Mapping[str, Any], fail_on: str, rss_limit_s: float = 0.0) -> list[str]:
    """What makes the run fail under ``--fail-on``, as ``run episode E: criterion`` lines (empty
    when it passes): ``collision``, any collision; ``violation``, any failed criterion. The
    shielded run is judged when there is one, else the raw run.

    Raises:
        ValueError: ``fail_on`` is not one of :data:`FAIL_ON`.
    """
    if fail_on not in FAIL_ON:
        raise ValueError(f"--fail-on must be one of {', '.join(FAIL_ON)}, got {fail_on!r}")
    run = "shielded" if "shielded" in report["runs"] else report["runs"][0]
    chosen: Callable[[str], bool] = (lambda kind: kind == "collision") if fail_on == "collision" \
        else bool  # fmt: skip
    return [
        f"{run} episode {episode['episode']}: {criterion}"
        for episode in report["episodes"][run]
        for criterion, kind, _ in _verdicts(episode, rss_limit_s)
        if kind and chosen(kind)
    ]
