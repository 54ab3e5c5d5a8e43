"""The controller's whole configuration: one section per part, loadable from TOML, named profiles.

A profile is a TOML file in `controller/profiles/` whose sections (`[decision]`, `[tracking]`,
`[planner]`, `[lateral]`, `[longitudinal]`, `[vehicle]`) override the defaults of the matching
config dataclass. `paper` reproduces the paper; `r152` is the same logic tuned to UN R152.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, get_type_hints

from controller.core import Controller
from controller.decision import DecisionConfig
from controller.lateral_mpc import LateralMpc, LateralMpcConfig
from controller.longitudinal import LongitudinalConfig, LongitudinalController
from controller.planner import EvasionPlannerQP, PlannerConfig
from controller.tracking import TrackingConfig
from controller.vehicle import VehicleConfig

PROFILE_DIR = Path(__file__).parent / "profiles"
VEHICLE_FILE = Path(__file__).parent / "vehicle_sedan.toml"


@dataclass(frozen=True)
class ControllerConfig:
    decision: DecisionConfig = field(default_factory=DecisionConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    lateral: LateralMpcConfig = field(default_factory=LateralMpcConfig)
    longitudinal: LongitudinalConfig = field(default_factory=LongitudinalConfig)
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)


def profiles() -> list[str]:
    """Names of the shipped profiles."""
    return sorted(p.stem for p in PROFILE_DIR.glob("*.toml"))


def _section(cls: type, values: dict[str, Any], where: str) -> Any:
    """Build one config dataclass from a TOML table, refusing unknown keys and wrong types."""
    if not isinstance(values, dict):
        raise ValueError(f"{where}: expected a table, got {type(values).__name__}")
    hints = get_type_hints(cls)
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {', '.join(unknown)}; known: {sorted(known)}")
    converted: dict[str, Any] = {}
    for key, value in values.items():
        hint = hints[key]
        if hint is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        elif hint is float or hint is int or hint is bool or hint is str:
            if not isinstance(value, hint) or (hint is not bool and isinstance(value, bool)):
                raise ValueError(f"{where}.{key}: expected {hint.__name__}, got {value!r}")
        elif isinstance(value, list):
            value = tuple(value)
        converted[key] = value
    return dataclasses.replace(cls(), **converted)


def config_from_dict(data: dict[str, Any], source: str) -> ControllerConfig:
    """A ControllerConfig from parsed TOML; `source` names the file in error messages."""
    types = {f.name: f.default_factory for f in dataclasses.fields(ControllerConfig)}
    unknown = sorted(set(data) - set(types))
    if unknown:
        names = ", ".join(unknown)
        raise ValueError(f"{source}: unknown section(s) {names}; known: {sorted(types)}")
    sections = {
        name: _section(type(types[name]()), data.get(name, {}), f"{source}: [{name}]")
        for name in types
    }
    return ControllerConfig(**sections)


def load_config(profile: str = "paper") -> ControllerConfig:
    """The named profile (or a TOML file path) over the identified vehicle values."""
    path = Path(profile) if profile.endswith(".toml") else PROFILE_DIR / f"{profile}.toml"
    if not path.is_file():
        raise ValueError(f"unknown controller profile {profile!r}; known: {', '.join(profiles())}")
    data = tomllib.loads(path.read_text())
    if VEHICLE_FILE.is_file() and "vehicle" not in data:
        data["vehicle"] = tomllib.loads(VEHICLE_FILE.read_text())
    return config_from_dict(data, str(path))


def build_controller(config: ControllerConfig | str = "paper") -> Controller:
    """A ready Controller with the real planner, MPC and longitudinal control."""
    cfg = load_config(config) if isinstance(config, str) else config
    return Controller(
        decision=cfg.decision,
        tracking=cfg.tracking,
        planner=EvasionPlannerQP(cfg.planner, cfg.vehicle),
        lateral=LateralMpc(cfg.lateral, cfg.vehicle),
        longitudinal=LongitudinalController(cfg.longitudinal, cfg.vehicle),
        vehicle=cfg.vehicle,
    )
