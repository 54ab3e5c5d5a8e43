"""`mil trace` away from the repository, and the first FMU build saying what it does."""

from __future__ import annotations

import io
import subprocess
import tomllib
from pathlib import Path

import pytest
from ux_helpers import REPO, env, mil

from mil import fmu_notice
from mil.cli import main

JUNIT = (
    "<testsuite><testcase classname='t' name='a'><properties>"
    "<property name='requirement' value='UX-015'/></properties></testcase></testsuite>"
)


@pytest.mark.req("UX-015")
def test_trace_outside_the_repository_uses_the_checkouts_catalog(tmp_path: Path) -> None:
    (tmp_path / "junit.xml").write_text(JUNIT, encoding="utf-8")
    done = subprocess.run(
        mil("trace", "junit.xml", "--no-fail"),
        cwd=tmp_path,
        env=env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    catalog = REPO / "mil_tests" / "requirements.toml"
    files = [catalog, *(catalog.parent / "requirements.d").glob("*.toml")]
    n = sum(len(tomllib.loads(f.read_text(encoding="utf-8"))["requirement"]) for f in files)
    assert f"{n} requirements: 1 verified" in done.stdout
    assert (tmp_path / "traceability.json").is_file()


@pytest.mark.req("UX-015")
def test_trace_without_any_catalog_says_how_to_point_at_one(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "junit.xml").write_text(JUNIT, encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("MIL_REQ_CATALOG", raising=False)
    monkeypatch.setattr("mil.cmd_trace.CHECKOUT_CATALOG", tmp_path / "none" / "requirements.toml")
    assert main(["trace", "junit.xml"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mil: error: no requirements catalog: ")
    assert "--catalog FILE" in err and "MIL_REQ_CATALOG" in err and err.count("\n") == 1
    own = tmp_path / "mine.toml"
    own.write_text(
        '[[requirement]]\nid = "UX-015"\ntitle = "x"\ntext = "t"\nsource = "s"\nacceptance = "a"\n'
    )
    monkeypatch.setenv("MIL_REQ_CATALOG", str(own))
    assert main(["trace", "junit.xml"]) == 0
    assert "1 requirements: 1 verified" in capsys.readouterr().out


@pytest.mark.req("UX-019")
def test_the_first_fmu_build_is_announced_once(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("MIL_CACHE_DIR", str(tmp_path / "cache"))
    built: list[Path] = []

    def stub(source_dir: Path, work: Path, build: object) -> None:  # the 15 s CMake build
        build.fmu.write_bytes(b"not an fmu")  # type: ignore[attr-defined]
        built.append(build.fmu)  # type: ignore[attr-defined]

    monkeypatch.setattr("models.fmu_build._build", stub)
    stream = io.StringIO()
    path = fmu_notice.ensure_fmu(stream)
    assert built == [path]
    line = stream.getvalue()
    assert line.startswith(f"mil: building the plant FMU into {path.parent} ")
    assert "about 15 s" in line and line.count("\n") == 1
    again = io.StringIO()
    assert fmu_notice.ensure_fmu(again) == path and again.getvalue() == "" and len(built) == 1
    monkeypatch.setenv("MIL_CACHE_DIR", str(tmp_path / "other"))
    assert main(["fmu", "build"]) == 0
    assert capsys.readouterr().err.startswith("mil: building the plant FMU into ")
