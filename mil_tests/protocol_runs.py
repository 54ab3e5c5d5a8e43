"""Shared by the protocol tests: one closed-loop run of a protocol point, its score recorded."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from mil.protocols import EGO_WIDTH, ProtocolPoint, score
from mil.runner import run_scenario


def run_point(
    point: ProtocolPoint, fmu_path: Path, profile: str, request: pytest.FixtureRequest
) -> dict[str, Any]:
    """The run's KPIs; its protocol score goes into the test's JUnit properties."""
    result = run_scenario(point.scenario(), fmu_path=fmu_path, profile=profile, plots=False)
    # Offsets and impact points are fractions of EGO_WIDTH: they are right only for this width.
    assert result.geometry.width == pytest.approx(EGO_WIDTH, abs=0.01)
    request.node.user_properties += [(k, str(v)) for k, v in score(result.kpis).items()]
    return result.kpis
