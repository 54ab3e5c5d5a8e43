"""The traceability model, its JUnit reader, its writers and `mil trace`, on hand-written inputs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mil import trace
from mil.catalog import Catalog, Requirement
from mil.cli import main

CATALOG = Catalog(
    requirements=(
        Requirement("R-001", "Brakes <hard>", "t", "UN R152 5.2.1.4", "a"),
        Requirement("R-002", "Warns", "t", "s", "a"),
        Requirement("R-003", "Skipped only", "t", "s", "a"),
        Requirement("R-004", "Untested", "t", "s", "a"),
    ),
    files=(Path("reqs.toml"),),
)

JUNIT = """<?xml version="1.0" encoding="utf-8"?>
<testsuites><testsuite name="pytest" tests="8">
  <testcase classname="mil_tests.test_a" name="test_ok" time="0.1">
    <properties><property name="requirement" value="R-001"/>
      <property name="requirement" value="R-002"/>
      <property name="requirements" value="R-001,R-002"/></properties>
  </testcase>
  <testcase classname="mil_tests.test_a" name="test_fails" time="0.1">
    <properties><property name="requirements" value="R-002, ZZ-009"/></properties>
    <failure message="assert 1 == 2">trace</failure>
  </testcase>
  <testcase classname="mil_tests.test_a" name="test_setup" time="0.1">
    <properties><property name="requirement" value="R-001"/></properties>
    <error message="failed on setup with boom">trace</error>
  </testcase>
  <testcase classname="mil_tests.test_a" name="test_skip" time="0">
    <properties><property name="requirement" value="R-003"/></properties>
    <skipped type="pytest.skip" message="later">x</skipped>
  </testcase>
  <testcase classname="mil_tests.test_a" name="test_xfail" time="0">
    <properties><property name="requirement" value="R-003"/></properties>
    <skipped type="pytest.xfail" message="known"/>
  </testcase>
  <testcase classname="mil_tests.test_a" name="test_xpass" time="0">
    <skipped message="xfail-marked test passes unexpectedly"/>
  </testcase>
  <testcase classname="mil_tests.test_a.TestK" name="test_twice[1]" time="0">
    <properties><property name="requirement" value="R-002"/></properties>
    <failure message="call failed">x</failure>
  </testcase>
  <testcase classname="mil_tests.test_a.TestK" name="test_twice[1]" time="0">
    <properties><property name="requirement" value="R-002"/></properties>
    <error message="failed on teardown">x</error>
  </testcase>
</testsuite></testsuites>
"""


@pytest.fixture
def junit_file(tmp_path: Path) -> Path:
    path = tmp_path / "reports" / "junit.xml"
    path.parent.mkdir()
    path.write_text(JUNIT)
    return path


@pytest.mark.req("TRC-007")
@pytest.mark.parametrize(
    ("nodeid", "expected"),
    [
        ("mil_tests/test_a.py::test_b", ("mil_tests.test_a", "test_b")),
        ("mil_tests/test_a.py::TestK::test_b[1-x]", ("mil_tests.test_a.TestK", "test_b[1-x]")),
        ("test_a.py::test_b[a::b/c]", ("test_a", "test_b[a::b/c]")),
        ("mil_tests/sub/test_a.py", ("", "mil_tests.sub.test_a")),  # a collection error
        ("a/b.py::T::U::test[x[1]]", ("a.b.T.U", "test[x[1]]")),
    ],
)
def test_junit_name_follows_pytest_junitxml(nodeid: str, expected: tuple[str, str]) -> None:
    assert trace.junit_name(nodeid) == expected


@pytest.mark.req("TRC-007")
def test_junit_name_with_prefix() -> None:
    assert trace.junit_name("t.py::T::test_x", "ci") == ("ci.t.T", "test_x")


@pytest.mark.req("TRC-007")
def test_results_from_junit_outcomes_and_ids(junit_file: Path) -> None:
    got = [(r.test, r.outcome, r.requirements) for r in trace.results_from_junit(junit_file)]
    assert got == [
        ("mil_tests.test_a::test_ok", "passed", ("R-001", "R-002")),
        ("mil_tests.test_a::test_fails", "failed", ("R-002", "ZZ-009")),
        ("mil_tests.test_a::test_setup", "error", ("R-001",)),
        ("mil_tests.test_a::test_skip", "skipped", ("R-003",)),
        ("mil_tests.test_a::test_xfail", "xfailed", ("R-003",)),
        ("mil_tests.test_a::test_xpass", "failed", ()),
        ("mil_tests.test_a.TestK::test_twice[1]", "failed", ("R-002",)),
        ("mil_tests.test_a.TestK::test_twice[1]", "error", ("R-002",)),
    ]


@pytest.mark.req("TRC-005", "TRC-007")
def test_build_verdicts(junit_file: Path) -> None:
    model = trace.build(CATALOG, trace.results_from_junit(junit_file), str(junit_file))
    assert [(r.id, r.verdict) for r in model.requirements] == [
        ("R-001", "failed"),  # a pass and a setup error
        ("R-002", "failed"),
        ("R-003", "not verified"),  # a skip and an xfail
        ("R-004", "missing"),
    ]
    twice = [t for t in model.requirements[1].tests if t.name == "test_twice[1]"]
    assert [t.outcome for t in twice] == ["failed"]  # merged: the worse outcome stands
    assert [(r.id, [t.name for t in r.tests]) for r in model.unknown] == [
        ("ZZ-009", ["test_fails"])
    ]
    assert [t.name for t in model.untagged] == ["test_xpass"]
    assert model.missing == ("R-004",)
    assert model.summary() == {
        "requirements": 4,
        "verified": 0,
        "failed": 2,
        "not verified": 1,
        "missing": 1,
        "tests": 6,
        "untagged_tests": 1,
        "unknown_ids": 1,
    }


@pytest.mark.req("TRC-005")
@pytest.mark.parametrize(
    ("outcomes", "verdict"),
    [
        ([], "missing"),
        (["passed"], "verified"),
        (["passed", "skipped", "xfailed"], "verified"),
        (["skipped"], "not verified"),
        (["xfailed", "not run"], "not verified"),
        (["passed", "error"], "failed"),
        (["skipped", "failed"], "failed"),
    ],
)
def test_verdict_rules(outcomes: list[str], verdict: str) -> None:
    assert trace.verdict_of(outcomes) == verdict


def _small_model() -> trace.Traceability:
    results = [
        trace.CaseResult("m", "test_b", "passed", ("R-001",)),
        trace.CaseResult("m", "test_a", "skipped", ("R-001", "R-003")),
    ]
    return trace.build(CATALOG, results, "pytest run")


@pytest.mark.req("TRC-005")
def test_csv_rows() -> None:
    assert trace.to_csv(_small_model()) == (
        "requirement,title,source,verdict,test,outcome\n"
        "R-001,Brakes <hard>,UN R152 5.2.1.4,verified,m::test_a,skipped\n"
        "R-001,Brakes <hard>,UN R152 5.2.1.4,verified,m::test_b,passed\n"
        "R-002,Warns,s,missing,,\n"
        "R-003,Skipped only,s,not verified,m::test_a,skipped\n"
        "R-004,Untested,s,missing,,\n"
    )


@pytest.mark.req("TRC-005")
def test_json_document() -> None:
    data = json.loads(trace.to_json(_small_model()))
    assert data["format"] == "mil-traceability/1"
    assert data["requirements"][2] == {
        "id": "R-003",
        "title": "Skipped only",
        "source": "s",
        "verdict": "not verified",
        "tests": [{"test": "m::test_a", "outcome": "skipped"}],
    }
    assert data["summary"]["missing"] == 2
    assert data["untagged_tests"] == [] and data["unknown_requirements"] == []


@pytest.mark.req("TRC-005")
def test_html_is_one_escaped_page() -> None:
    page = trace.to_html(_small_model())
    assert page.startswith("<!DOCTYPE html>") and page.count("<table>") == 1
    assert "Brakes &lt;hard&gt;" in page and "<hard>" not in page
    row = page[page.index('<tr id="R-003">') :].split("</tr>")[0]
    assert '<td class="v not-verified">not verified</td>' in row
    assert "4 requirements: 1 verified, 0 failed, 1 not verified, 2 missing." in page


@pytest.mark.req("TRC-007")
def test_mil_trace_writes_beside_the_junit_file(
    junit_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    catalog = tmp_path / "requirements.toml"
    catalog.write_text(
        '[[requirement]]\nid = "R-001"\ntitle = "x"\ntext = "t"\nsource = "s"\nacceptance = "a"\n'
    )
    # R-001's test failed: exit code 1 (a requirement not met), 0 with --no-fail
    assert main(["trace", str(junit_file), "--catalog", str(catalog), "--no-fail"]) == 0
    assert main(["trace", str(junit_file), "--catalog", str(catalog)]) == 1
    out = capsys.readouterr().out
    assert sorted(p.name for p in junit_file.parent.glob("traceability.*")) == [
        "traceability.csv",
        "traceability.html",
        "traceability.json",
    ]
    assert "1 requirements: 0 verified, 1 failed, 0 not verified, 0 missing" in out
    assert "not in the catalog: R-002" in out
    data = json.loads((junit_file.parent / "traceability.json").read_text())
    assert data["origin"] == str(junit_file)
    assert [r["id"] for r in data["unknown_requirements"]] == ["R-002", "R-003", "ZZ-009"]


@pytest.mark.req("TRC-007")
def test_mil_trace_strict_names_missing_requirements(
    junit_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    catalog = tmp_path / "requirements.toml"
    entries = "".join(
        f'[[requirement]]\nid = "{i}"\ntitle = "x"\ntext = "t"\nsource = "s"\nacceptance = "a"\n'
        for i in ("R-001", "R-002", "R-003", "Q-007", "ZZ-009")
    )
    catalog.write_text(entries)
    argv = ["trace", str(junit_file), "--catalog", str(catalog), "--out", str(tmp_path / "o")]
    assert main([*argv, "--no-fail"]) == 0
    assert main([*argv, "--strict"]) == 1
    err = capsys.readouterr().err
    assert "mil: --strict: requirements without a test: Q-007" in err


@pytest.mark.req("TRC-007")
@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "no such JUnit XML file"),
        ("<testsuites><testcase", "not a readable JUnit XML file"),
        ("<html></html>", "not a JUnit XML file (root element <html>)"),
        ("<testsuite><testcase classname='a'/></testsuite>", "a <testcase> has no name"),
    ],
)
def test_mil_trace_bad_junit(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str | None, message: str
) -> None:
    junit = tmp_path / "junit.xml"
    if content is not None:
        junit.write_text(content)
    catalog = tmp_path / "requirements.toml"
    catalog.write_text(
        '[[requirement]]\nid = "R-001"\ntitle = "x"\ntext = "t"\nsource = "s"\nacceptance = "a"\n'
    )
    assert main(["trace", str(junit), "--catalog", str(catalog)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"mil: error: {junit}: {message}")
    assert "Traceback" not in err
