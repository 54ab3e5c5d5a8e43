"""A small hand-written OpenSCENARIO 1.2 scenario (one element a line) for the refusal tests,
which change one piece of it at a time."""

from __future__ import annotations

from pathlib import Path

from mil_tests import xosc_builders as b

TELEPORT = "<PrivateAction><TeleportAction><Position>{}</Position></TeleportAction></PrivateAction>"
SPEED = (
    "<PrivateAction><LongitudinalAction><SpeedAction>"
    '<SpeedActionDynamics dynamicsShape="{shape}" value="{value}" dynamicsDimension="{dim}"/>'
    '<SpeedActionTarget><AbsoluteTargetSpeed value="{target}"/></SpeedActionTarget>'
    "</SpeedAction></LongitudinalAction></PrivateAction>"
)
BASE = f"""<?xml version="1.0" encoding="utf-8"?>
<OpenSCENARIO>
<FileHeader revMajor="1" revMinor="2" date="2024-01-01T00:00:00" description="base" author="t"/>
<ParameterDeclarations>
<ParameterDeclaration name="Speed" parameterType="double" value="20"/>
<ParameterDeclaration name="Mode" parameterType="string" value="brake"/>
</ParameterDeclarations>
<CatalogLocations/>
<RoadNetwork>
<LogicFile filepath="road.xodr"/>
</RoadNetwork>
<Entities>
<ScenarioObject name="Ego">
<Vehicle name="sedan" vehicleCategory="car">
<BoundingBox><Center x="1.375" y="0" z="0.75"/>
<Dimensions width="1.85" length="4.85" height="1.5"/></BoundingBox>
</Vehicle>
</ScenarioObject>
<ScenarioObject name="lead">
<Vehicle name="car" vehicleCategory="car">
<BoundingBox><Center x="0" y="0" z="0.75"/>
<Dimensions width="1.9" length="4.5" height="1.5"/></BoundingBox>
</Vehicle>
</ScenarioObject>
</Entities>
<Storyboard>
<Init>
<Actions>
<Private entityRef="Ego">
{TELEPORT.format('<WorldPosition x="0" y="0" h="0"/>')}
{SPEED.format(shape="step", value="0", dim="time", target="$Speed")}
</Private>
<Private entityRef="lead">
{TELEPORT.format('<WorldPosition x="60" y="0" h="0"/>')}
{SPEED.format(shape="step", value="0", dim="time", target="10")}
</Private>
</Actions>
</Init>
<Story name="story">
<Act name="act">
<ManeuverGroup name="group" maximumExecutionCount="1">
<Actors selectTriggeringEntities="false">
<EntityRef entityRef="lead"/>
</Actors>
<Maneuver name="maneuver">
<Event name="brake" priority="override">
<Action name="brake-action">
{SPEED.format(shape="linear", value="6", dim="rate", target="0")}
</Action>
<StartTrigger>
<ConditionGroup>
<Condition name="when" delay="0" conditionEdge="none">
<ByValueCondition>
<SimulationTimeCondition value="1" rule="greaterThan"/>
</ByValueCondition>
</Condition>
</ConditionGroup>
</StartTrigger>
</Event>
</Maneuver>
</ManeuverGroup>
<StartTrigger>
<ConditionGroup>
<Condition name="act-start" delay="0" conditionEdge="none">
<ByValueCondition>
<SimulationTimeCondition value="0" rule="greaterOrEqual"/>
</ByValueCondition>
</Condition>
</ConditionGroup>
</StartTrigger>
</Act>
</Story>
<StopTrigger>
<ConditionGroup>
<Condition name="end" delay="0" conditionEdge="none">
<ByValueCondition>
<SimulationTimeCondition value="5" rule="greaterThan"/>
</ByValueCondition>
</Condition>
</ConditionGroup>
</StopTrigger>
</Storyboard>
</OpenSCENARIO>
"""
TIME_CONDITION = '<SimulationTimeCondition value="1" rule="greaterThan"/>'
BRAKE_ACTION = SPEED.format(shape="linear", value="6", dim="rate", target="0")
LEAD_TELEPORT = TELEPORT.format('<WorldPosition x="60" y="0" h="0"/>')


def entity_condition(condition: str, triggering: str = "Ego") -> str:
    """A ByEntityCondition in place of the event's time condition."""
    return (
        f'<ByEntityCondition><TriggeringEntities triggeringEntitiesRule="any">'
        f'<EntityRef entityRef="{triggering}"/></TriggeringEntities>'
        f"<EntityCondition>{condition}</EntityCondition></ByEntityCondition>"
    )


def write_base(folder: Path, text: str = BASE, name: str = "base.xosc") -> Path:
    """The scenario (changed as given) beside its road."""
    if not (folder / "road.xodr").exists():
        b.write_road(folder / "road.xodr")
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path
