"""The compiled encoders of the high-rate streams (`sitl.mavlink.compiled_streams`) against
pymavlink: every frame byte for byte what pymavlink's `pack` gives for `streams`' message, on
random snapshots (setpoints with and without each part, armed and disarmed, anywhere on Earth)."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from sitl.autopilot.autopilot import Autopilot, AttitudeTarget
from sitl.autopilot.inputs import Estimate
from sitl.autopilot.params import Parameters, default_specs
from sitl.autopilot.position_control import PositionSetpoint
from sitl.dynamics.battery import BatteryState
from sitl.geo import GeoReference
from sitl.mavlink import compiled_streams as cs
from sitl.mavlink import streams
from sitl.mavlink.snapshot import Home, LinkErrors, VehicleSnapshot
from sitl.scenario import default_scenario
from sitl.sensors.imu import ImuSample

MODEL = default_scenario().vehicles[0].model
small = st.floats(-50.0, 50.0, allow_nan=False)
vec3 = st.tuples(small, small, small)
unit = st.floats(-1.0, 1.0, allow_nan=False)
quat = st.tuples(unit, unit, unit, unit).filter(lambda q: sum(c * c for c in q) > 0.05).map(
    lambda q: tuple(c / math.sqrt(sum(v * v for v in q)) for c in q))
maybe = lambda s: st.one_of(st.none(), s)  # noqa: E731
position = st.one_of(st.none(), st.tuples(maybe(small), maybe(small), maybe(small)))
setpoint = st.one_of(st.none(), st.builds(PositionSetpoint, position, maybe(vec3), maybe(vec3),
                                          st.floats(-4.0, 4.0), st.floats(-2.0, 2.0)))


@st.composite
def snapshots(draw) -> VehicleSnapshot:
    ap = Autopilot(Parameters(default_specs(MODEL, 1)), 0.004, 0.0)
    ap.attitude_target = AttitudeTarget(draw(quat), draw(vec3), draw(st.floats(0.0, 1.0)))
    ap.position_target = draw(setpoint)
    ap.motor_outputs = draw(maybe(st.tuples(*[st.floats(0.0, 1.0)] * 4)))
    t_us = draw(st.integers(0, 2**32 * 1000 - 1))
    est = Estimate(t_us, draw(vec3), draw(vec3), draw(quat), draw(vec3))
    geo = GeoReference(draw(st.floats(-85.0, 85.0)), draw(st.floats(-180.0, 180.0)), draw(st.floats(-100.0, 4000.0)))
    home = Home(geo.lat_deg, geo.lon_deg, geo.alt_amsl_m + draw(st.floats(-5.0, 5.0)))
    origin = (draw(small), draw(small), 0.0)
    imu = ImuSample(draw(st.integers(0, 2**53)), draw(vec3), draw(vec3))
    return VehicleSnapshot(t_us, est, imu, ap, BatteryState(), 4, 5000.0, home, geo, origin, LinkErrors())


def pymavlink_frame(msg, seq: int) -> bytes:
    mav = mavlink.MAVLink(None, srcSystem=7, srcComponent=1)
    mav.seq = seq
    return bytes(msg.pack(mav))


@settings(max_examples=200, deadline=None)
@given(snapshots(), st.lists(st.sampled_from(range(len(cs.MESSAGES))), min_size=1, max_size=len(cs.MESSAGES)),
       st.integers(0, 255))
def test_every_frame_is_pymavlinks(s, slots, seq):
    frames = cs.FrameWriter().frames(cs.snapshot_row(s), slots, seq, 7, 1)
    assert len(frames) == len(slots)
    for k, (slot, frame) in enumerate(zip(slots, frames)):
        expected = pymavlink_frame(streams.STREAMS[cs.MESSAGES[slot].id](s), (seq + k) % 256)
        assert frame == expected, cs.MESSAGES[slot].msgname


def test_every_compiled_stream_is_a_stream():
    assert set(cs.SLOT) <= set(streams.STREAMS)
