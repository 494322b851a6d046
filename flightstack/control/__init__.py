"""Position controllers of the companion (each `reset()` + `update(t, estimate, reference)`)."""

from flightstack.control.base import Controller, VehicleParameters
from flightstack.control.fixed_time_smc import FixedTimeGains, FixedTimeSmc
from flightstack.control.position_pid import PidGains, PositionPid


def make_controller(gains: PidGains | FixedTimeGains, vehicle: VehicleParameters) -> Controller:
    """The controller a `[companion.controller]` table chose, for one vehicle."""
    if isinstance(gains, FixedTimeGains):
        return FixedTimeSmc(gains, vehicle)
    return PositionPid(gains, vehicle)
