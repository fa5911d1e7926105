"""The ego vehicle's dimensions: nuPlan's Chrysler Pacifica, the one copy every package uses."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class VehicleParameters:
    """nuPlan ``get_pacifica_parameters()``; derived quantities computed as nuPlan does (rear axle = ego origin)."""

    width: float = 2.297  # [m]
    front_length: float = 4.049  # [m] rear axle to front bumper
    rear_length: float = 1.127  # [m] rear axle to rear bumper
    wheel_base: float = 3.089  # [m]
    cog_position_from_rear_axle: float = 1.67  # [m]
    height: float = 1.777  # [m]

    @property
    def length(self) -> float:
        return self.front_length + self.rear_length

    @property
    def half_length(self) -> float:
        return self.length / 2.0

    @property
    def half_width(self) -> float:
        return self.width / 2.0

    @property
    def rear_axle_to_center(self) -> float:
        return abs(self.half_length - self.rear_length)


PACIFICA = VehicleParameters()
