"""The offset between the companion's clock and a vehicle's, from MAVLink TIMESYNC.

The companion sends TIMESYNC(tc1 = 0, ts1 = its clock, ns); the autopilot answers with
tc1 = its own clock (PX4: its boot time; the SITL: simulated time) and ts1 echoed. One
exchange gives the round trip r = t_back - ts1 and, assuming a symmetric path, the offset
theta = tc1 - (ts1 + t_back) / 2 (vehicle clock minus companion clock), uncertain by r / 2.
As NTP and PX4's own Timesync do, the estimate is the exchange with the smallest round trip
among the last `window`: its error is at most half that round trip.

Pure: times are given, nothing is read from a clock here (the node passes its monotonic
clock). In lockstep the vehicle's clock is simulated time, which runs at its own pace, so the
offset drifts with the real-time factor; the estimate is then a figure of the link, not a
clock to fly by (the companion flies on the vehicles' stamps in any case).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass


@dataclass(frozen=True)
class Exchange:
    round_trip_ns: int
    offset_ns: float  # vehicle clock - companion clock


class TimeSync:
    def __init__(self, window: int = 10):
        self.exchanges: deque[Exchange] = deque(maxlen=window)
        self.round_trips_ns: list[int] = []  # every exchange's, for the manifest

    def answer(self, ts1_ns: int, tc1_ns: int, now_ns: int) -> Exchange | None:
        """A TIMESYNC answer (our ts1 echoed, their tc1) received at now_ns; None if it is no
        answer to a request of ours (in the future, or not newer than the window's)."""
        r = now_ns - ts1_ns
        if r < 0 or tc1_ns <= 0:
            return None
        e = Exchange(r, tc1_ns - (ts1_ns + now_ns) / 2.0)
        self.exchanges.append(e)
        self.round_trips_ns.append(r)
        return e

    @property
    def best(self) -> Exchange | None:
        """The window's exchange with the smallest round trip."""
        return min(self.exchanges, key=lambda e: e.round_trip_ns, default=None)
