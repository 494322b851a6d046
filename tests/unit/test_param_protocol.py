"""The parameter protocol's list download (paced, per link) and PX4's ground-station parameters."""

from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from sitl.autopilot.params import INERT, Parameters, default_specs, px4_setup_specs
from sitl.mavlink.param_protocol import LIST_RATE_HZ, ParameterProtocol, bytewise_float_to_int
from sitl.vehicle_model import load_vehicle_model

ROOT = Path(__file__).resolve().parents[2]


class Link:
    def __init__(self):
        self.sent = []
        self.to: set = set()

    def send_to(self, addr, m):
        self.sent.append(m)
        self.to.add(addr)


@pytest.fixture
def protocol():
    model = load_vehicle_model(ROOT / "configs/vehicles/paper000_quad.toml")
    return ParameterProtocol(1, Parameters(default_specs(model, 1)), lambda r: None, lambda sev, text: None)


def request_list():
    return mavlink.MAVLink_param_request_list_message(1, 1)


def run(protocol, seconds, period_us=4000, t0_us=0):
    for k in range(int(seconds * 1e6 / period_us) + 1):
        protocol.tick(t0_us + k * period_us)


def test_list_is_paced_and_complete_in_index_order(protocol):
    link = Link()
    protocol.request_list(link, request_list(), ("127.0.0.1", 5000))
    run(protocol, 0.1)
    assert len(link.sent) == pytest.approx(0.1 * LIST_RATE_HZ, abs=10)  # not one burst
    run(protocol, 5.0, t0_us=104_000)
    n = len(protocol.params)
    assert [m.param_index for m in link.sent] == list(range(n))
    assert all(m.param_count == n for m in link.sent) and link.to == {("127.0.0.1", 5000)}  # the requester only


def test_a_repeated_request_restarts_the_list_instead_of_adding_one(protocol):
    link = Link()
    for _ in range(20):
        protocol.request_list(link, request_list(), ("127.0.0.1", 5000))
    run(protocol, 5.0)
    assert len(link.sent) == len(protocol.params)


def test_two_requesters_each_get_the_whole_list(protocol):
    a, b = Link(), Link()
    protocol.request_list(a, request_list(), ("127.0.0.1", 5000))
    protocol.request_list(b, request_list(), ("127.0.0.1", 5000))
    protocol.request_list(b, request_list(), ("127.0.0.1", 5001))  # a second ground station on b
    run(protocol, 5.0)
    n = len(protocol.params)
    assert len(a.sent) == n and len(b.sent) == 2 * n and b.to == {("127.0.0.1", 5000), ("127.0.0.1", 5001)}


def test_px4_ground_station_parameters_are_served_with_px4_types_and_stored(protocol):
    params = protocol.params
    px4 = {s.name: s for s in px4_setup_specs()}
    assert len(px4) > 500 and {"SYS_AUTOSTART", "COM_FLTMODE1", "BAT1_N_CELLS", "GF_ACTION", "RC_MAP_THROTTLE",
                                "CAL_ACC0_ID", "NAV_DLL_ACT", "RTL_DESCEND_ALT"} <= set(px4)
    autostart = protocol.value("SYS_AUTOSTART")
    assert autostart.param_type == mavlink.MAV_PARAM_TYPE_INT32
    assert bytewise_float_to_int(autostart.param_value) == 10040
    assert params.spec("GF_ACTION").doc == INERT
    # the SITL's own definitions win over PX4's list
    assert params["MAV_SYS_ID"] == 1 and params.spec("MPC_THR_HOVER").doc != INERT
    assert params.set("GF_MAX_HOR_DIST", 120.0) is None and params["GF_MAX_HOR_DIST"] == 120.0
    assert params.set("COM_FLTMODE1", 2.5) is not None  # an integer stays one
