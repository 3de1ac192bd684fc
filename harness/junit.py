"""JUnit XML of a command's checks, the format CI servers (Jenkins, GitLab, GitHub) show as test results.

`report --junit FILE` writes one test case per floor (its run, the measured figure and the floor),
`campaign --junit FILE` one per run (ok, or failed with its message). A floor missed or a run
failed is a `failure`; a floor this run could not check is `skipped`. The file is written under
a temporary name and renamed, so a CI server never reads half of it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from xml.etree import ElementTree


@dataclass(frozen=True)
class Case:
    """One test case: `group` becomes its class name (`<suite>.<group>`), `message` what was measured."""

    name: str
    group: str
    passed: bool
    message: str
    checked: bool = True
    seconds: float = 0.0


def write_junit(path: Path, suite: str, cases: list[Case], seconds: float, started: datetime) -> Path:
    """Write the cases as the test suite `suite` (run at `started`, taking `seconds` [s]) to `path`."""
    failures = sum(c.checked and not c.passed for c in cases)
    skipped = sum(not c.checked for c in cases)
    counts = {"tests": str(len(cases)), "failures": str(failures), "errors": "0", "skipped": str(skipped),
              "time": f"{seconds:.3f}"}
    root = ElementTree.Element("testsuites", name=suite, **counts)
    suite_element = ElementTree.SubElement(root, "testsuite", name=suite, timestamp=started.isoformat(timespec="seconds"),
                                           **counts)
    for case in cases:
        element = ElementTree.SubElement(suite_element, "testcase", classname=f"{suite}.{case.group}", name=case.name,
                                         time=f"{case.seconds:.3f}")
        if not case.checked:
            ElementTree.SubElement(element, "skipped", message=case.message)
        elif not case.passed:
            ElementTree.SubElement(element, "failure", message=case.message).text = case.message
        else:
            ElementTree.SubElement(element, "system-out").text = case.message
    ElementTree.indent(root)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f"{path.name}.partial")
    ElementTree.ElementTree(root).write(partial, encoding="UTF-8", xml_declaration=True)
    os.replace(partial, path)
    return path
