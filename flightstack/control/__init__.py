"""Position controllers of the companion (each `reset(thrust_n)` + `update(t, estimate, reference)`)."""

from flightstack.control.base import Controller, VehicleParameters
from flightstack.control.cog_compensated import CogCompensatedPd, CogPdGains
from flightstack.control.fixed_time_smc import FixedTimeGains, FixedTimeSmc
from flightstack.control.hierarchical import FeedForwardPd, HierarchicalGains, SlidingModeGains
from flightstack.control.position_pid import PidGains, PositionPid

KINDS = ((CogPdGains, CogCompensatedPd), (FixedTimeGains, FixedTimeSmc), (HierarchicalGains, FeedForwardPd),
         (SlidingModeGains, FeedForwardPd), (PidGains, PositionPid))
#: the `[companion.controller]` tables, told apart by their `kind`
CONTROLLER_GAINS = tuple(gains for gains, _ in KINDS)


def make_controller(gains, vehicle: VehicleParameters) -> Controller:
    """The controller a `[companion.controller]` table chose, for one vehicle."""
    for gains_type, controller in KINDS:
        if isinstance(gains, gains_type):
            return controller(gains, vehicle)
    raise TypeError(f"no controller for {type(gains).__name__}")
