"""Start-up of issue 18: `mil run --no-plots` imports neither the MDF4 writer nor the
plotting library, and writes the MF4 file only when `--mf4` asks for it; `--help` imports no
pydantic (only `mil trace` reads the requirements catalog with it)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from mil.results import read_csv, read_mf4

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = "pedestrian-low"


def _run_in_fresh_process(
    out: Path, *extra: str, prelude: str = ""
) -> tuple[subprocess.CompletedProcess, set[str]]:
    """`mil run SCENARIO --no-plots --no-reference --out OUT EXTRA` in a fresh interpreter (this
    checkout first, `prelude` run before) and the top-level packages it had imported when the
    command returned."""
    argv = ["run", SCENARIO, "--no-plots", "--no-reference", "--out", str(out), *extra]
    code = (
        f"import json, sys\n{prelude}\nimport mil.cli\n"
        f"status = mil.cli.main({argv!r})\n"
        "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))\n"
        "sys.exit(status)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True, text=True
    )
    loaded = set(json.loads(done.stdout.splitlines()[-1])) if done.returncode == 0 else set()
    return done, loaded


@pytest.mark.req("PRP-003")
def test_run_without_mf4_imports_no_mdf_writer_and_no_plotting(tmp_path: Path) -> None:
    done, loaded = _run_in_fresh_process(tmp_path / "run")
    assert done.returncode == 0, done.stderr
    assert not loaded & {"asammdf", "matplotlib", "pandas", "sympy"}, sorted(loaded)
    written = {p.name for p in (tmp_path / "run").iterdir()}
    assert "timeseries.mf4" not in written
    assert {"kpis.json", "timeseries.csv", "channels.json", "run.json"} <= written


@pytest.mark.req("PRP-003")
def test_run_with_mf4_writes_the_same_series_as_the_csv(tmp_path: Path) -> None:
    pytest.importorskip("asammdf", reason="the mdf extra is not installed")
    done, loaded = _run_in_fresh_process(tmp_path / "run", "--mf4")
    assert done.returncode == 0, done.stderr
    assert "asammdf" in loaded
    csv = read_csv(tmp_path / "run" / "timeseries.csv")
    mf4 = read_mf4(tmp_path / "run" / "timeseries.mf4")
    assert set(csv) == set(mf4)
    for name, values in csv.items():
        assert values.tobytes() == mf4[name].tobytes(), name


@pytest.mark.req("PRP-003")
def test_a_reused_folder_loses_the_old_mf4_when_none_is_asked_for(tmp_path: Path) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "timeseries.mf4").write_bytes(b"an earlier run's file")
    done, _ = _run_in_fresh_process(out)
    assert done.returncode == 0, done.stderr
    assert not (out / "timeseries.mf4").exists()


@pytest.mark.req("PRP-003")
def test_mf4_without_asammdf_is_one_line_naming_the_option(tmp_path: Path) -> None:
    # sys.modules[name] = None makes `import asammdf` raise ImportError, as when not installed
    done, _ = _run_in_fresh_process(
        tmp_path / "run", "--mf4", prelude="sys.modules['asammdf'] = None"
    )
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mil: error: --mf4:"), done.stderr
    assert "asammdf" in lines[0]
    assert not (tmp_path / "run").exists()


@pytest.mark.req("PRP-004")
@pytest.mark.parametrize("command", ["", "run", "trace", "bench"])
def test_help_imports_no_pydantic(command: str) -> None:
    argv = ["--help"] if not command else [command, "--help"]
    code = (
        "import contextlib, io, json, sys\nimport mil.cli\n"
        "with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
        f"    mil.cli.main({argv!r})\n"
        "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    loaded = set(json.loads(done.stdout.splitlines()[-1]))
    assert not loaded & {"pydantic", "pydantic_core", "numpy"}, sorted(loaded)
