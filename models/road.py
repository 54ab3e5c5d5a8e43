"""The road: straight lanes in the road frame and the friction the tires find on it.

Road frame: x along the road, y = 0 at the ego lane's centre, left positive. The ego lane has
`lanes_left` lanes beside it to the left and `lanes_right` to the right, all `lane_width` wide.
Friction is `friction` everywhere except inside friction zones (x_start <= x < x_end), where the
zone's `mu` applies; where zones overlap, the later one in the list wins.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FrictionZone:
    x_start: float
    x_end: float
    mu: float


@dataclass(frozen=True)
class RoadSpec:
    lane_width: float = 3.5
    lanes_left: int = 0
    lanes_right: int = 0
    friction: float = 1.0
    friction_zones: tuple[FrictionZone, ...] = ()
    friction_estimate: float = 1.0  # the controller's friction estimate over the true friction

    @property
    def y_left(self) -> float:
        """Left edge of the leftmost lane, m."""
        return (self.lanes_left + 0.5) * self.lane_width

    @property
    def y_right(self) -> float:
        """Right edge of the rightmost lane, m (negative)."""
        return -(self.lanes_right + 0.5) * self.lane_width

    def lane_lines(self) -> list[float]:
        """y of every lane marking, from right to left, edges included."""
        n = self.lanes_left + self.lanes_right + 2
        return [self.y_right + i * self.lane_width for i in range(n)]

    def mu_at(self, x: float) -> float:
        """Friction coefficient at road position x."""
        mu = self.friction
        for zone in self.friction_zones:
            if zone.x_start <= x < zone.x_end:
                mu = zone.mu
        return mu
