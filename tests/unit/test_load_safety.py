"""Issue 18, load safety and the boundary's manners: a flooding peer gets a bounded share of a
vehicle link's work per control period while the link's remote (the companion, the ground
station it sends to) is always read; a port in use is named; a peer's garbage parameter id is
not echoed as it came."""

import socket
import time

import pytest

from gcs.ports import free_port_block
from sitl.mavlink.link import MAX_DATAGRAMS_PER_PERIOD, UdpLink


@pytest.fixture
def link():
    bind = free_port_block(2)
    remote = bind + 1
    lk = UdpLink(("127.0.0.1", bind), ("127.0.0.1", remote))
    yield lk
    lk.close()


def test_a_flood_is_cut_at_the_budget_and_counted_and_the_remote_still_gets_through(link):
    flood = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(link.remote)
    try:
        for k in range(500):
            flood.sendto(b"junk %d" % k, link.bind_address)
        for k in range(5):
            peer.sendto(b"setpoint %d" % k, link.bind_address)
        got = []
        for _ in range(20):  # until the socket is drained
            got += link.receive()
        from_flood = [d for d, a, _ in got if a != link.remote]
        assert len(from_flood) == MAX_DATAGRAMS_PER_PERIOD
        assert link.over_budget == 500 - MAX_DATAGRAMS_PER_PERIOD
        assert [d for d, a, _ in got if a == link.remote] == [b"setpoint %d" % k for k in range(5)]
        link.new_period()
        flood.sendto(b"again", link.bind_address)
        assert [d for d, _, _ in link.receive()] == [b"again"]  # a new period, a new budget
    finally:
        flood.close()
        peer.close()


def test_a_datagram_comes_with_when_it_arrived_not_when_it_was_read(link):
    """The kernel's receive stamp (SO_TIMESTAMPNS): the telemetry-to-setpoint latency is measured to
    the answer's arrival, however long the SITL takes to read it."""
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        before = time.time()
        peer.sendto(b"setpoint", link.bind_address)
        time.sleep(0.3)  # the SITL busy with the rest of its period
        reading = time.time()
        [(data, _, arrived_s)] = link.receive()
        assert data == b"setpoint" and before <= arrived_s < reading
    finally:
        peer.close()


def test_a_port_in_use_is_named(link):
    with pytest.raises(OSError, match=f"127.0.0.1:{link.bind_address[1]}"):
        UdpLink(link.bind_address, link.remote)


def test_a_garbage_parameter_id_is_not_echoed_as_it_came():
    from sitl.mavlink.param_protocol import printable

    assert printable("MPC_THR_HOVER") == "MPC_THR_HOVER"
    assert printable("\x1b[2J\ufffd<x>") == "??2J??x?"


def test_saturating_error_counters_are_said_once():
    """SYS_STATUS's error counters are uint16: past 65535 the vehicle says so, once (STATUSTEXT),
    and the manifest keeps the full count."""
    from gcs.ports import sitl_port_bases
    from sitl.runtime.fleet import Fleet
    from sitl.scenario import default_scenario

    fleet = Fleet(default_scenario(1).on_ports(*sitl_port_bases(1)))
    try:
        ep = fleet.endpoints[0]
        said = []
        ep._statustext = lambda severity, text: said.append(text)
        ep.errors["malformed"] = 65535
        fleet.step()
        assert not said
        ep.errors["malformed"] += 2
        for _ in range(3):
            fleet.step()
        assert len(said) == 1 and "65535" in said[0]
        assert ep.link_errors().total == 65537
    finally:
        fleet.close()
