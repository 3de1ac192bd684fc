"""The JUnit XML of `report --junit` and `campaign --junit` (harness/junit.py) is what CI servers read:
one test case per check, a failure with its message, a check that could not be made skipped."""

from __future__ import annotations

from datetime import datetime, timezone
from xml.etree import ElementTree

from harness.junit import Case, write_junit


def test_cases_become_test_cases_with_failures_and_skips(tmp_path):
    cases = [Case("fmu_defaults, step_steer, road_truck_18t, laden", "fmu_defaults", True,
                  "in-plane worst 1.86 % (floor 4 %)", seconds=2.5),
             Case("fmu_defaults, sine_with_dwell, road_truck_18t, empty", "fmu_defaults", False,
                  "in-plane worst 4.20 % (floor 4 %)"),
             Case("super_twisting_bounds", "super_twisting_bounds", False, "the floors are for 10 ms", checked=False)]
    path = write_junit(tmp_path / "ci" / "floors.xml", "report", cases, 12.0,
                       datetime(2026, 1, 2, 3, 4, 5, tzinfo=timezone.utc))
    assert sorted(p.name for p in path.parent.iterdir()) == ["floors.xml"]  # no partial file left
    root = ElementTree.parse(path).getroot()
    assert root.tag == "testsuites" and root.get("tests") == "3" and root.get("failures") == "1"
    suite = root.find("testsuite")
    assert suite.get("skipped") == "1" and suite.get("errors") == "0" and suite.get("time") == "12.000"
    assert suite.get("timestamp") == "2026-01-02T03:04:05+00:00"
    passed, failed, skipped = suite.findall("testcase")
    assert passed.get("classname") == "report.fmu_defaults" and passed.get("time") == "2.500"
    assert passed.find("failure") is None and passed.find("system-out").text == "in-plane worst 1.86 % (floor 4 %)"
    assert failed.find("failure").get("message") == "in-plane worst 4.20 % (floor 4 %)"
    assert skipped.find("skipped").get("message") == "the floors are for 10 ms" and skipped.find("failure") is None
