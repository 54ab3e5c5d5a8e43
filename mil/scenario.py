"""Scenario files, format v1 (TOML): load, apply overrides, validate, save.

A scenario is a built-in name (`mil/scenarios/<name>.toml`) or a file. Overrides address the raw
TOML by dotted path before validation (`ego.speed`, `road.friction`, `sensor.noise_position`,
actors by name: `actor.lead.x`, `actor.lead.event.0.when.gap`), so an override is validated like
the file itself. Every problem is one `UserError` naming the file, the key and the reason.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from mil.ego_measurement import EgoSensorSpec
from mil.errors import UserError
from models.actors import ACTOR_TYPES, ActorEvent, ActorSpec, Trigger, half_extent_x
from models.driver import DriverAction, DriverSpec
from models.road import FrictionZone, RoadSpec
from models.sensor import SensorSpec
from models.vehicle_params import available_vehicles

BUILTIN_DIR = Path(__file__).parent / "scenarios"
FORMAT = 1
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_-]*$")
_REQUIRED = object()
_TRIGGER_KEYS = ("time", "gap")


@dataclass(frozen=True)
class EgoSpec:
    speed: float
    vehicle: str = "sedan"
    y: float = 0.0  # lateral start position of the ego's centre line, m


@dataclass(frozen=True)
class Scenery:
    """Something drawn in the top view that the sensor and the collision check ignore (a house)."""

    name: str
    x: float
    y: float
    length: float
    width: float
    heading: float = 0.0


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    duration: float
    road: RoadSpec
    ego: EgoSpec
    actors: tuple[ActorSpec, ...] = ()
    sensor: SensorSpec = SensorSpec()
    ego_sensors: EgoSensorSpec = EgoSensorSpec()
    driver: DriverSpec | None = None
    scenery: tuple[Scenery, ...] = ()
    primary: str | None = None  # the actor `final_gap` and the driver's gap refer to
    source: str = field(default="", compare=False)

    def actor(self, name: str) -> ActorSpec:
        for a in self.actors:
            if a.name == name:
                return a
        raise KeyError(name)

    @property
    def primary_actor(self) -> ActorSpec | None:
        """The named primary actor, else the first one, else None."""
        if self.primary is not None:
            return self.actor(self.primary)
        return self.actors[0] if self.actors else None


def builtin_names() -> list[str]:
    return sorted(p.stem for p in BUILTIN_DIR.glob("*.toml"))


def _resolve(source: str | Path) -> Path:
    path = Path(source)
    if isinstance(source, str) and (BUILTIN_DIR / f"{source}.toml").is_file():
        return BUILTIN_DIR / f"{source}.toml"
    if path.is_file():
        return path
    if path.suffix == ".toml" or "/" in str(source):
        raise UserError(f"{source}: no such scenario file")
    raise UserError(
        f"unknown scenario {str(source)!r}: not a built-in ({', '.join(builtin_names())}) "
        "and no such file"
    )


def load_scenario(source: str | Path, overrides: Mapping[str, object] | None = None) -> Scenario:
    """The validated scenario from a built-in name or a TOML file, with `overrides` applied."""
    path = _resolve(source)
    where = str(source) if path.parent == BUILTIN_DIR and str(source) == path.stem else str(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{where}: not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{where}: cannot be read: {exc}") from None
    if overrides:
        raw = apply_overrides(raw, overrides)
    return scenario_from_dict(raw, where)


def parse_set(items: Iterable[str]) -> dict[str, object]:
    """`--set` arguments `KEY=VALUE` to overrides; VALUE is read as a TOML value, else a string."""
    out: dict[str, object] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise UserError(f"--set {item!r}: expected KEY=VALUE, for example ego.speed=20")
        try:
            value: object = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        out[key] = value
    return out


def apply_overrides(raw: Mapping[str, Any], overrides: Mapping[str, object]) -> dict[str, Any]:
    """A copy of the raw TOML with each dotted-path override set (validated afterwards)."""
    data = copy.deepcopy(dict(raw))
    for dotted, value in overrides.items():
        parts = dotted.split(".")
        if not all(parts):
            raise UserError(f"--set {dotted}: empty part in the key")
        node: Any = data
        for i, part in enumerate(parts[:-1]):
            node = _child(node, part, parts[: i + 1], dotted)
        last = parts[-1]
        if isinstance(node, dict) and "__actors__" in node:
            raise UserError(f"--set {dotted}: give a field of the actor, e.g. {dotted}.x=50")
        if isinstance(node, list):
            node[_index(node, last, dotted)] = value
            continue
        if not isinstance(node, dict):
            raise UserError(f"--set {dotted}: {'.'.join(parts[:-1])} is not a table")
        if last in _TRIGGER_KEYS:
            for other in _TRIGGER_KEYS:
                node.pop(other, None)
        node[last] = value
    return data


def _index(node: list, part: str, dotted: str) -> int:
    if not part.isdigit() or int(part) >= len(node):
        raise UserError(f"--set {dotted}: {part!r} is not an index 0..{len(node) - 1}")
    return int(part)


def _child(node: Any, part: str, prefix: list[str], dotted: str) -> Any:
    if prefix == ["actor"]:
        actors = node.get("actor") if isinstance(node, dict) else None
        if not isinstance(actors, list):
            raise UserError(f"--set {dotted}: the scenario has no actors")
        return {"__actors__": actors}
    if isinstance(node, dict) and "__actors__" in node:
        actors = node["__actors__"]
        if part.isdigit():
            return actors[_index(actors, part, dotted)]
        for actor in actors:
            if isinstance(actor, dict) and actor.get("name") == part:
                return actor
        names = ", ".join(str(a.get("name")) for a in actors if isinstance(a, dict))
        raise UserError(f"--set {dotted}: no actor named {part!r} (actors: {names})")
    if isinstance(node, list):
        return node[_index(node, part, dotted)]
    if not isinstance(node, dict):
        raise UserError(f"--set {dotted}: {'.'.join(prefix[:-1])} is not a table")
    if part not in node:
        node[part] = {}
    return node[part]


class _Checker:
    """Reads one raw TOML document; every complaint names the file and the dotted key."""

    def __init__(self, where: str) -> None:
        self.where = where

    def fail(self, key: str, reason: str) -> UserError:
        return UserError(f"{self.where}: {key}: {reason}" if key else f"{self.where}: {reason}")

    def table(self, value: Any, key: str, allowed: Iterable[str]) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(key, f"expected a table, got {_kind(value)}")
        allowed = list(allowed)
        for k in value:
            if k not in allowed:
                prefix = f"{key}.{k}" if key else k
                raise self.fail(prefix, f"unknown key (allowed here: {', '.join(allowed)})")
        return value

    def number(
        self,
        tbl: dict[str, Any],
        key: str,
        path: str,
        default: Any = _REQUIRED,
        lo: float | None = None,
        hi: float | None = None,
        lo_open: bool = False,
        hi_open: bool = False,
        hint: str = "",
    ) -> float:
        full = f"{path}.{key}" if path else key
        if key not in tbl:
            if default is _REQUIRED:
                raise self.fail(full, "missing (required)")
            return default
        v = tbl[key]
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.fail(full, f"expected a number, got {_kind(v)}")
        v = float(v)
        if not math.isfinite(v):
            raise self.fail(full, f"must be finite, got {v}")
        below = lo is not None and (v <= lo if lo_open else v < lo)
        above = hi is not None and (v >= hi if hi_open else v > hi)
        if below or above:
            left = "(" if lo_open else "["
            right = ")" if hi_open else "]"
            lo_s = "-inf" if lo is None else f"{lo:g}"
            hi_s = "inf" if hi is None else f"{hi:g}"
            extra = f"; {hint}" if hint else ""
            raise self.fail(full, f"must be in {left}{lo_s}, {hi_s}{right}, got {v:g}{extra}")
        return v

    def integer(
        self, tbl: dict[str, Any], key: str, path: str, default: Any, lo: int, hi: int
    ) -> int:
        full = f"{path}.{key}" if path else key
        if key not in tbl:
            return default
        v = tbl[key]
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(full, f"expected an integer, got {_kind(v)}")
        if not lo <= v <= hi:
            raise self.fail(full, f"must be an integer in [{lo}, {hi}], got {v}")
        return v

    def string(self, tbl: dict[str, Any], key: str, path: str, default: Any = _REQUIRED) -> str:
        full = f"{path}.{key}" if path else key
        if key not in tbl:
            if default is _REQUIRED:
                raise self.fail(full, "missing (required)")
            return default
        v = tbl[key]
        if not isinstance(v, str):
            raise self.fail(full, f"expected a string, got {_kind(v)}")
        return v

    def array_of_tables(self, tbl: dict[str, Any], key: str, path: str) -> list[dict[str, Any]]:
        full = f"{path}.{key}" if path else key
        v = tbl.get(key, [])
        if not isinstance(v, list):
            raise self.fail(full, f"expected an array of tables ([[{full}]]), got {_kind(v)}")
        for i, item in enumerate(v):
            if not isinstance(item, dict):
                raise self.fail(f"{full}.{i}", f"expected a table, got {_kind(item)}")
        return v

    def trigger(self, value: Any, key: str, extra: Iterable[str] = ()) -> Trigger:
        tbl = self.table(value, key, [*_TRIGGER_KEYS, *extra])
        given = [k for k in _TRIGGER_KEYS if k in tbl]
        if len(given) != 1:
            raise self.fail(key, "needs exactly one of time (s) or gap (m), e.g. { gap = 30.0 }")
        if given[0] == "time":
            t = self.number(tbl, "time", key, lo=0.0, hint="an event before the start (t = 0)")
            return Trigger(time=t)
        return Trigger(gap=self.number(tbl, "gap", key, lo=0.0, lo_open=True))


def _kind(v: Any) -> str:
    names = {dict: "a table", list: "an array", str: "a string", bool: "a boolean"}
    for t, name in names.items():
        if isinstance(v, t):
            return f"{name} ({v!r})" if t in (str, bool) else name
    if isinstance(v, int | float):
        return f"a number ({v!r})"
    return type(v).__name__


def scenario_from_dict(raw: Mapping[str, Any], where: str) -> Scenario:
    """Validate a parsed scenario document; `where` names it in error messages."""
    c = _Checker(where)
    top = c.table(
        dict(raw),
        "",
        [
            "format",
            "name",
            "description",
            "duration",
            "primary",
            "road",
            "ego",
            "actor",
            "sensor",
            "ego_sensors",
            "driver",
            "scenery",
        ],
    )
    c.integer(top, "format", "", FORMAT, FORMAT, FORMAT)
    name = c.string(top, "name", "")
    if not name.strip():
        raise c.fail("name", "must not be empty")
    duration = c.number(top, "duration", "", lo=0.0, hi=600.0, lo_open=True)
    road = _road(c, top.get("road", {}))
    if "ego" not in top:
        raise c.fail("ego", "missing (required table [ego] with at least speed)")
    ego = _ego(c, top["ego"], road)
    actors = _actors(c, top, duration)
    primary = c.string(top, "primary", "", None)
    if primary is not None and primary not in {a.name for a in actors}:
        raise c.fail("primary", f"no actor named {primary!r}")
    return Scenario(
        name=name,
        description=c.string(top, "description", "", ""),
        duration=duration,
        road=road,
        ego=ego,
        actors=actors,
        sensor=_sensor(c, top.get("sensor", {})),
        ego_sensors=_ego_sensors(c, top.get("ego_sensors", {})),
        driver=_driver(c, top["driver"]) if "driver" in top else None,
        scenery=_scenery(c, top),
        primary=primary,
        source=where,
    )


def _mu(c: _Checker, tbl: dict[str, Any], key: str, path: str, default: Any) -> float:
    hint = "tire-road friction: dry asphalt is about 1.0, ice about 0.1"
    return c.number(tbl, key, path, default, lo=0.0, hi=1.5, lo_open=True, hint=hint)


def _road(c: _Checker, value: Any) -> RoadSpec:
    allowed = [
        "lane_width",
        "lanes_left",
        "lanes_right",
        "friction",
        "friction_zone",
        "friction_estimate",
    ]
    tbl = c.table(value, "road", allowed)
    zones = []
    for i, z in enumerate(c.array_of_tables(tbl, "friction_zone", "road")):
        key = f"road.friction_zone.{i}"
        c.table(z, key, ["x_start", "x_end", "mu"])
        x0 = c.number(z, "x_start", key)
        x1 = c.number(z, "x_end", key)
        if x1 <= x0:
            raise c.fail(f"{key}.x_end", f"must be greater than x_start ({x0:g}), got {x1:g}")
        zones.append(FrictionZone(x0, x1, _mu(c, z, "mu", key, _REQUIRED)))
    return RoadSpec(
        lane_width=c.number(tbl, "lane_width", "road", 3.5, lo=2.0, hi=6.0),
        lanes_left=c.integer(tbl, "lanes_left", "road", 0, 0, 6),
        lanes_right=c.integer(tbl, "lanes_right", "road", 0, 0, 6),
        friction=_mu(c, tbl, "friction", "road", 1.0),
        friction_zones=tuple(zones),
        friction_estimate=c.number(tbl, "friction_estimate", "road", 1.0, lo=0.1, hi=3.0),
    )


def _ego(c: _Checker, value: Any, road: RoadSpec) -> EgoSpec:
    tbl = c.table(value, "ego", ["speed", "vehicle", "y"])
    vehicle = c.string(tbl, "vehicle", "ego", "sedan")
    if vehicle not in available_vehicles():
        shipped = ", ".join(available_vehicles())
        raise c.fail("ego.vehicle", f"unknown vehicle {vehicle!r} (shipped: {shipped})")
    y = c.number(tbl, "y", "ego", 0.0, lo=road.y_right, hi=road.y_left, hint="off the road")
    return EgoSpec(speed=c.number(tbl, "speed", "ego", lo=0.0, hi=70.0), vehicle=vehicle, y=y)


def _actors(c: _Checker, top: dict[str, Any], duration: float) -> tuple[ActorSpec, ...]:
    out: list[ActorSpec] = []
    for i, a in enumerate(c.array_of_tables(top, "actor", "")):
        name = a.get("name")
        path = f"actor.{name}" if isinstance(name, str) and _NAME.match(name) else f"actor.{i}"
        allowed = [
            "name",
            "type",
            "length",
            "width",
            "x",
            "y",
            "heading",
            "speed",
            "lateral_speed",
            "visible",
            "event",
        ]
        c.table(a, path, allowed)
        name = c.string(a, "name", path)
        if not _NAME.match(name):
            raise c.fail(f"{path}.name", f"must be a letter then letters, digits, - or _: {name!r}")
        if any(o.name == name for o in out):
            raise c.fail(f"{path}.name", f"{name!r} names two actors; names must be unique")
        kind = c.string(a, "type", path)
        if kind not in ACTOR_TYPES:
            raise c.fail(f"{path}.type", f"must be one of {', '.join(ACTOR_TYPES)}, got {kind!r}")
        length = c.number(a, "length", path, lo=0.0, hi=30.0, lo_open=True)
        width = c.number(a, "width", path, lo=0.0, hi=5.0, lo_open=True)
        x = c.number(a, "x", path)
        heading = c.number(a, "heading", path, 0.0, lo=-2 * math.pi, hi=2 * math.pi)
        start_gap = x - half_extent_x(length, width, heading)
        events = []
        for j, e in enumerate(c.array_of_tables(a, "event", path)):
            events.append(_event(c, e, f"{path}.event.{j}", duration, start_gap))
        visible = c.trigger(a["visible"], f"{path}.visible") if "visible" in a else None
        out.append(
            ActorSpec(
                name=name,
                type=kind,
                length=length,
                width=width,
                x=x,
                y=c.number(a, "y", path),
                heading=heading,
                speed=c.number(a, "speed", path, 0.0, lo=0.0, hi=70.0),
                lateral_speed=c.number(a, "lateral_speed", path, 0.0, lo=-20.0, hi=20.0),
                visible=visible,
                events=tuple(events),
            )
        )
    return tuple(out)


def _event(c: _Checker, value: Any, path: str, duration: float, start_gap: float) -> ActorEvent:
    actions = ["accel", "speed", "heading", "lateral_speed"]
    tbl = c.table(value, path, ["when", *actions])
    if "when" not in tbl:
        raise c.fail(f"{path}.when", "missing (required), for example when = { time = 2.0 }")
    when = c.trigger(tbl["when"], f"{path}.when")
    if when.time is not None and when.time > duration:
        raise c.fail(f"{path}.when.time", f"{when.time:g} s is after the end ({duration:g} s)")
    if when.gap is not None and when.gap >= start_gap:
        raise c.fail(
            f"{path}.when.gap",
            f"{when.gap:g} m is not less than the actor's gap at the start ({start_gap:g} m), "
            "so it would fire before the run starts; use when = { time = 0.0 } for that",
        )
    if not any(k in tbl for k in actions):
        raise c.fail(path, f"does nothing: give at least one of {', '.join(actions)}")
    return ActorEvent(
        when=when,
        accel=c.number(tbl, "accel", path, None, lo=-15.0, hi=15.0),
        speed=c.number(tbl, "speed", path, None, lo=0.0, hi=70.0),
        heading=c.number(tbl, "heading", path, None, lo=-2 * math.pi, hi=2 * math.pi),
        lateral_speed=c.number(tbl, "lateral_speed", path, None, lo=-20.0, hi=20.0),
    )


def _ego_sensors(c: _Checker, value: Any) -> EgoSensorSpec:
    """The `[ego_sensors]` table: noise and bias of the ego's wheel speeds and IMU."""
    noise = ("wheel_speed_noise", "accel_noise", "yaw_rate_noise")
    bias = ("wheel_speed_scale", "accel_bias", "yaw_rate_bias")
    tbl = c.table(value, "ego_sensors", [*noise, *bias, "seed"])
    values = {k: c.number(tbl, k, "ego_sensors", 0.0, lo=0.0, hi=5.0) for k in noise}
    values.update({k: c.number(tbl, k, "ego_sensors", 0.0, lo=-1.0, hi=1.0) for k in bias})
    seed = c.integer(tbl, "seed", "ego_sensors", 1, 0, 2**31 - 1)
    return EgoSensorSpec(**values, seed=seed)


def _sensor(c: _Checker, value: Any) -> SensorSpec:
    keys = ["range", "fov", "noise_position", "noise_speed", "latency", "dropout", "seed"]
    tbl = c.table(value, "sensor", keys)
    d = SensorSpec()
    return SensorSpec(
        range=c.number(tbl, "range", "sensor", d.range, lo=0.0, hi=1000.0, lo_open=True),
        fov=c.number(tbl, "fov", "sensor", d.fov, lo=0.0, hi=2 * math.pi, lo_open=True),
        noise_position=c.number(tbl, "noise_position", "sensor", 0.0, lo=0.0, hi=10.0),
        noise_speed=c.number(tbl, "noise_speed", "sensor", 0.0, lo=0.0, hi=10.0),
        latency=c.number(tbl, "latency", "sensor", 0.0, lo=0.0, hi=1.0),
        dropout=c.number(tbl, "dropout", "sensor", 0.0, lo=0.0, hi=1.0, hi_open=True),
        seed=c.integer(tbl, "seed", "sensor", d.seed, 0, 2**63 - 1),
    )


def _driver(c: _Checker, value: Any) -> DriverSpec:
    tbl = c.table(value, "driver", ["override"])
    if "override" not in tbl:
        raise c.fail("driver.override", "missing, for example { time = 3.0, steer_torque = 5.0 }")
    actions = ["steer_torque", "brake_pedal", "accel_pedal"]
    path = "driver.override"
    when = c.trigger(tbl["override"], path, actions)
    o = tbl["override"]
    if not any(k in o for k in actions):
        raise c.fail(path, f"does nothing: give at least one of {', '.join(actions)}")
    action = DriverAction(
        steer_torque=c.number(o, "steer_torque", path, 0.0, lo=-50.0, hi=50.0),
        brake_pedal=c.number(o, "brake_pedal", path, 0.0, lo=0.0, hi=1.0),
        accel_pedal=c.number(o, "accel_pedal", path, 0.0, lo=0.0, hi=1.0),
    )
    return DriverSpec(when=when, action=action)


def _scenery(c: _Checker, top: dict[str, Any]) -> tuple[Scenery, ...]:
    out = []
    for i, s in enumerate(c.array_of_tables(top, "scenery", "")):
        path = f"scenery.{i}"
        c.table(s, path, ["name", "x", "y", "length", "width", "heading"])
        out.append(
            Scenery(
                name=c.string(s, "name", path, ""),
                x=c.number(s, "x", path),
                y=c.number(s, "y", path),
                length=c.number(s, "length", path, lo=0.0, lo_open=True),
                width=c.number(s, "width", path, lo=0.0, lo_open=True),
                heading=c.number(s, "heading", path, 0.0),
            )
        )
    return tuple(out)


def _trigger_dict(t: Trigger) -> dict[str, float]:
    return {"time": t.time} if t.time is not None else {"gap": t.gap}


def _drop_none(d: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in d.items() if v is not None}


def scenario_to_dict(s: Scenario) -> dict[str, Any]:
    """The scenario as a format-v1 document with every default written out."""
    road: dict[str, Any] = {
        "lane_width": s.road.lane_width,
        "lanes_left": s.road.lanes_left,
        "lanes_right": s.road.lanes_right,
        "friction": s.road.friction,
    }
    if s.road.friction_estimate != 1.0:
        road["friction_estimate"] = s.road.friction_estimate
    if s.road.friction_zones:
        road["friction_zone"] = [
            {"x_start": z.x_start, "x_end": z.x_end, "mu": z.mu} for z in s.road.friction_zones
        ]
    doc: dict[str, Any] = {
        "format": FORMAT,
        "name": s.name,
        "description": s.description,
        "duration": s.duration,
    }
    if s.primary is not None:
        doc["primary"] = s.primary
    doc["road"] = road
    doc["ego"] = {"speed": s.ego.speed, "vehicle": s.ego.vehicle, "y": s.ego.y}
    doc["sensor"] = {
        "range": s.sensor.range,
        "fov": s.sensor.fov,
        "noise_position": s.sensor.noise_position,
        "noise_speed": s.sensor.noise_speed,
        "latency": s.sensor.latency,
        "dropout": s.sensor.dropout,
        "seed": s.sensor.seed,
    }
    if not s.ego_sensors.ideal:
        doc["ego_sensors"] = dataclasses.asdict(s.ego_sensors)
    if s.driver is not None:
        a = s.driver.action
        doc["driver"] = {
            "override": {
                **_trigger_dict(s.driver.when),
                "steer_torque": a.steer_torque,
                "brake_pedal": a.brake_pedal,
                "accel_pedal": a.accel_pedal,
            }
        }
    actors = []
    for a in s.actors:
        d: dict[str, Any] = {
            "name": a.name,
            "type": a.type,
            "length": a.length,
            "width": a.width,
            "x": a.x,
            "y": a.y,
            "heading": a.heading,
            "speed": a.speed,
            "lateral_speed": a.lateral_speed,
        }
        if a.visible is not None:
            d["visible"] = _trigger_dict(a.visible)
        if a.events:
            d["event"] = [
                _drop_none(
                    {
                        "when": _trigger_dict(e.when),
                        "accel": e.accel,
                        "speed": e.speed,
                        "heading": e.heading,
                        "lateral_speed": e.lateral_speed,
                    }
                )
                for e in a.events
            ]
        actors.append(d)
    if actors:
        doc["actor"] = actors
    if s.scenery:
        doc["scenery"] = [
            {
                "name": x.name,
                "x": x.x,
                "y": x.y,
                "length": x.length,
                "width": x.width,
                "heading": x.heading,
            }
            for x in s.scenery
        ]
    return doc


def scenario_to_toml(s: Scenario) -> str:
    """The scenario as run, as a format-v1 TOML text that loads back to an equal Scenario."""
    return tomli_w.dumps(scenario_to_dict(s))
