"""Every command that writes results leaves its provenance record: the single-file outputs
(campaign report, campaign export) carry it beside them as FILE.provenance.json."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest
from ux_helpers import numeric_campaign

from mil.cli import main
from mil.provenance import sha256_of


@pytest.fixture(autouse=True)
def helpers_on_path(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PYTHONPATH", str(Path(__file__).resolve().parent))


@pytest.mark.req("UX-023")
def test_report_and_export_write_their_provenance_beside_them(tmp_path: Path) -> None:
    path, db = numeric_campaign(tmp_path), tmp_path / "c.sqlite"
    argv = ["campaign", "run", str(path), "--db", str(db), "--workers", "1", "--limit", "3"]
    assert main(argv) == 0
    report, csv = tmp_path / "r.html", tmp_path / "rows.csv"
    assert main(["campaign", "report", str(db), "--out", str(report)]) == 0
    assert main(["campaign", "export", str(db), "--csv", str(csv)]) == 0
    for out, command in ((report, "report"), (csv, "export")):
        record = json.loads((tmp_path / f"{out.name}.provenance.json").read_text())
        assert record["command"][:3] == ["mil", "campaign", command]
        assert str(out) in record["command"]
        profile = record["profile"]
        assert profile["name"] == "paper"
        assert profile["sha256"] == hashlib.sha256(Path(profile["file"]).read_bytes()).hexdigest()
        assert sha256_of(Path(profile["file"])) == profile["sha256"]
