"""Every built-in and protocol scenario exported to OpenSCENARIO 1.2 and run from the .xosc file
gives bit-identical KPIs to the TOML run; the files validate against the ASAM schemas."""

from __future__ import annotations

from pathlib import Path

import pytest

from mil.openscenario.exporter import export_scenario
from mil.openscenario.schema import errors, schema_for
from mil.runner import run_scenario
from mil.scenario import BUILTIN_DIR, load_scenario

FILES = sorted(BUILTIN_DIR.glob("*.toml")) + sorted((BUILTIN_DIR / "protocols").glob("*.toml"))


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, Path]]:
    out = tmp_path_factory.mktemp("xosc")
    return {f.stem: export_scenario(load_scenario(f), out) for f in FILES}


@pytest.mark.req("OSC-001")
@pytest.mark.parametrize("file", FILES, ids=[f.stem for f in FILES])
def test_exported_files_validate_against_the_asam_schemas(exported, file: Path) -> None:
    xosc_path, road_path = exported[file.stem]
    assert schema_for(xosc_path) == "OpenSCENARIO_1_2.xsd"
    assert schema_for(road_path) == "opendrive_17_core.xsd"
    assert errors(xosc_path) == []
    assert errors(road_path) == []


@pytest.mark.req("OSC-001")
def test_the_schema_check_can_fail(exported, tmp_path: Path) -> None:
    xosc_path, _ = exported["ncap-ccrs"]
    broken = tmp_path / "broken.xosc"
    text = xosc_path.read_text(encoding="utf-8")
    broken.write_text(text.replace("<Storyboard>", "<Storyboard><Bogus/>"), encoding="utf-8")
    assert errors(broken) and "Bogus" in errors(broken)[0]


@pytest.mark.req("OSC-002")
@pytest.mark.parametrize("file", FILES, ids=[f.stem for f in FILES])
def test_round_trip_gives_bit_identical_kpis(exported, file: Path) -> None:
    original = load_scenario(file)
    imported = load_scenario(exported[file.stem][0])
    assert imported == original  # the same scenario model, field by field
    a = dict(run_scenario(original, plots=False).kpis)
    c = dict(run_scenario(imported, plots=False).kpis)
    a.pop("wall_time")
    c.pop("wall_time")
    assert c == a
