"""`mil run FILE.xosc`, `mil scenario show` and `mil scenario export` from the command line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mil.cli import main
from mil.scenario import load_scenario
from mil_tests.osc_refusal_base import BASE, write_base


@pytest.mark.req("OSC-009")
def test_run_an_openscenario_file_with_a_parameter(tmp_path: Path, capsys) -> None:
    path = write_base(tmp_path)
    out = tmp_path / "run"
    code = main(
        ["run", str(path), "--set", "param.Speed=15", "--json", "--no-plots", "--out", str(out)]
    )
    assert code == 0
    kpis = json.loads(capsys.readouterr().out)
    assert kpis["sim_time"] <= 5.0 + 1e-9
    scenario = (out / "scenario.toml").read_text()
    assert "speed = 15.0" in scenario  # the ego's speed from the overridden parameter


@pytest.mark.req("OSC-009")
def test_show_prints_toml_that_loads_back_to_the_same_scenario(tmp_path: Path, capsys) -> None:
    path = write_base(tmp_path)
    assert main(["scenario", "show", str(path)]) == 0
    toml = tmp_path / "shown.toml"
    toml.write_text(capsys.readouterr().out)
    shown = load_scenario(toml)
    assert shown == load_scenario(path)
    assert shown.actor("lead").events[0].accel == -6.0


@pytest.mark.req("OSC-009")
def test_export_a_built_in_writes_both_files(tmp_path: Path, capsys) -> None:
    assert (
        main(["scenario", "export", "pedestrian-high", "--to", "xosc", "--out", str(tmp_path)]) == 0
    )
    printed = capsys.readouterr().out.split()
    assert printed == [
        str(tmp_path / "pedestrian-high.xosc"),
        str(tmp_path / "pedestrian-high.xodr"),
    ]
    assert load_scenario(printed[0]) == load_scenario("pedestrian-high")
    assert (
        main(["scenario", "export", "pedestrian-high", "--to", "sumo", "--out", str(tmp_path)]) == 2
    )
    assert "--to sumo: only xosc" in capsys.readouterr().err


@pytest.mark.req("OSC-009", "OSC-007")
def test_a_refusal_is_one_line_and_exit_2_before_any_run(tmp_path: Path, capsys) -> None:
    path = write_base(
        tmp_path,
        BASE.replace(
            'vehicleCategory="car">\n<BoundingBox><Center x="0"',
            'vehicleCategory="tram">\n<BoundingBox><Center x="0"',
        ),
    )
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "<Vehicle>: vehicleCategory 'tram' is not supported" in err
    assert not out.exists()  # nothing ran
    assert main(["run", str(write_base(tmp_path, BASE, "good.xosc")), "--ego", "nobody"]) == 2
    assert "--ego nobody: no such entity" in capsys.readouterr().err
    assert main(["campaign", "run", str(tmp_path / "missing.xosc")]) == 2
    assert "missing.xosc: no such file" in capsys.readouterr().err


@pytest.mark.req("OSC-009")
def test_the_readme_examples(capsys) -> None:
    from mil.openscenario.distribution import load_distribution

    folder = Path(__file__).resolve().parent.parent / "examples" / "openscenario"
    assert main(["scenario", "show", str(folder / "ccr.xosc")]) == 0
    assert 'name = "target"' in capsys.readouterr().out
    s = load_scenario(folder / "ccr.xosc", {"param.EgoSpeedKmh": 40.0})
    assert s.ego.speed == pytest.approx(40 / 3.6, abs=1e-12)
    cases = load_distribution(folder / "ccr-speeds.xosc").cases()
    assert [c.overrides["param.EgoSpeedKmh"] for c in cases] == [10.0, 20.0, 30.0, 40.0, 50.0]
