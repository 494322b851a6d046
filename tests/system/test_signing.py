"""MAVLink 2 signing end to end (docs/faults.md, "Signing"): a SITL whose scenario names a key
refuses every unsigned command, from any port, and every one signed with another key or
replayed, while a ground station with the key is answered; a companion with the key flies
through it; and a companion gives an unsigned vehicle its key on its own link."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from sitl.mavlink.signing import SigningKey, write_key_file
from tests.system.mavlink_udp import MavlinkUdp
from tests.system.test_serial_link import serial_line  # noqa: F401 - the fixture

ROOT = Path(__file__).resolve().parents[2]
SQUARE1 = ROOT / "configs" / "scenarios" / "square1.toml"
KEY = SigningKey(bytes(range(1, 33)))


def _signed_scenario(tmp_path: Path, base: Path = SQUARE1, extra: str = "") -> Path:
    """An overlay of base whose [security] names a key file kept beside it (not in it)."""
    write_key_file(tmp_path / "fleet.key", KEY)
    path = tmp_path / "signed.toml"
    path.write_text(f'extends = "{base}"\n[security]\nsigning_key_file = "fleet.key"\n{extra}')
    return path


def _with_key(peer: MavlinkUdp, secret: bytes) -> MavlinkUdp:
    s = peer.mav.signing
    s.secret_key, s.sign_outgoing, s.link_id = secret, True, 7
    s.timestamp = int((time.time() - 1420070400) * 100_000)
    s.allow_unsigned_callback = lambda mav, msgid: False
    return peer


def _param(peer: MavlinkUdp, name: str, to) -> float | None:
    peer.send(mavlink.MAVLink_param_request_read_message(1, 1, name.encode(), -1), to)
    m = peer.wait_for(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name, 3.0)
    return None if m is None else m.param_value


def test_signing_on_refuses_every_unsigned_command(sitl, tmp_path):
    manifest = tmp_path / "sitl.run.json"
    sim = sitl(str(_signed_scenario(tmp_path)), "--realtime", "--manifest", str(manifest))
    onboard, gcs_port = ("127.0.0.1", sim.ports.onboard_bind), ("127.0.0.1", sim.ports.gcs_bind)
    listener = MavlinkUdp(bind=("127.0.0.1", sim.ports.gcs_remote))  # where the GCS links send: no key
    owner = _with_key(MavlinkUdp(), KEY.secret)
    attacker, forger = MavlinkUdp(sys_id=250), _with_key(MavlinkUdp(sys_id=251), b"\x55" * 32)
    try:
        beat = listener.wait_for(lambda m: m.get_type() == "HEARTBEAT", 10.0)
        assert beat is not None and beat._header.incompat_flags & mavlink.MAVLINK_IFLAG_SIGNED  # it signs
        before = _param(owner, "MPC_XY_VEL_MAX", gcs_port)  # the key's holder is answered
        assert before is not None and before != 1.0
        commands = [
            mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 21196, 0, 0, 0, 0, 0),
            mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 4, 2, 0, 0, 0, 0),
            mavlink.MAVLink_param_set_message(1, 1, b"MPC_XY_VEL_MAX", 1.0, mavlink.MAV_PARAM_TYPE_REAL32),
            mavlink.MAVLink_setup_signing_message(1, 1, [0] * 32, 0),  # "signing off", unsigned
            mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, 1, 0b110111111000, 0, 0, -5, 0, 0, 0, 0,
                                                                   0, 0, 0, 0),
        ]
        rounds = 40
        for _ in range(rounds):  # 10 datagrams a port per round: within a period's budget from strangers
            for msg in commands:
                for to in (onboard, gcs_port):
                    attacker.send(msg, to)
                    forger.send(msg, to)
            time.sleep(0.01)
        request = owner.mav.param_request_read_encode(1, 1, b"MPC_XY_VEL_MAX", -1).pack(owner.mav)
        owner.mav.seq += 1
        owner.send_raw(request, gcs_port)
        assert owner.wait_for(lambda m: m.get_type() == "PARAM_VALUE", 3.0) is not None
        owner.send_raw(request, gcs_port)  # the same signed frame again: a replay
        time.sleep(1.0)
        beats = [m for m in listener.collect(1.5) if m.get_type() == "HEARTBEAT"]
        assert beats and not any(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED for m in beats)
        assert _param(owner, "MPC_XY_VEL_MAX", gcs_port) == before  # unchanged
    finally:
        for peer in (listener, owner, attacker, forger):
            peer.close()
        assert sim.stop() == 0
    vehicle = json.loads(manifest.read_text())["vehicles"][0]
    signing, sent = vehicle["signing"], rounds * len(commands) * 2
    assert signing["on"] and signing["unsigned"] == sent and signing["bad_signature"] == sent  # 100 % refused
    assert signing["replayed"] == 1 and signing["accepted"] == 3 and signing["signed_sent"] > 0
    assert vehicle["dropped_over_budget"] == 0


@pytest.mark.slow
def test_a_companion_with_the_key_flies_a_signed_vehicle(tmp_path):
    run = subprocess.run([sys.executable, "-m", "gcs", "run", str(_signed_scenario(tmp_path)), "--out",
                          str(tmp_path / "out"), "--lockstep"], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    sitl_run = json.loads((tmp_path / "out" / "sitl.run.json").read_text())
    companion = json.loads((tmp_path / "out" / "companion.run.json").read_text())
    signing = sitl_run["vehicles"][0]["signing"]
    assert signing["on"] and signing["accepted"] > 1000 and signing.get("unsigned", 0) == 0
    assert not [k for k in companion["link"] if "refused" in k], companion["link"]
    assert companion["signing"]["accepted"] > 1000
    assert "fleet.key" in sitl_run["scenario"]["signing_key_file"] and KEY.secret.hex() not in json.dumps(sitl_run)


def test_a_companion_gives_its_key_to_an_unsigned_vehicle(sitl, tmp_path, serial_line):
    """The SITL boots without a key; a companion with one, on the vehicle's serial line (a peer it
    knows: on udpin the key would go to whoever spoke first), gives it the key with
    SETUP_SIGNING; from then the vehicle signs everything and refuses what is not signed."""
    sitl_end, companion_end = serial_line
    plain = tmp_path / "plain.toml"
    plain.write_text(f'extends = "{SQUARE1}"\n[mocap]\nenabled = false\n')
    manifest = tmp_path / "sitl.run.json"
    sim = sitl(str(plain), "--realtime", "--manifest", str(manifest), "--onboard-serial", f"serial://{sitl_end}:921600")
    write_key_file(tmp_path / "fleet.key", KEY)
    listener = MavlinkUdp(bind=("127.0.0.1", sim.ports.gcs_remote))
    attacker = MavlinkUdp(sys_id=250)
    companion = subprocess.Popen([sys.executable, "-m", "flightstack", "run", str(plain), "--signing-key",
                                  str(tmp_path / "fleet.key"), "--connect", f"serial://{companion_end}:921600",
                                  "--timeout", "8", "--manifest", str(tmp_path / "companion.run.json")],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    try:
        on = listener.wait_for(lambda m: m.get_type() == "STATUSTEXT" and "Signing: on" in m.text, 60.0)
        assert on is not None
        beat = listener.wait_for(lambda m: m.get_type() == "HEARTBEAT", 3.0)
        assert beat._header.incompat_flags & mavlink.MAVLINK_IFLAG_SIGNED
        for _ in range(20):
            attacker.send(mavlink.MAVLink_param_set_message(1, 1, b"MPC_XY_VEL_MAX", 1.0, mavlink.MAV_PARAM_TYPE_REAL32),
                          ("127.0.0.1", sim.ports.gcs_bind))
            time.sleep(0.01)
        time.sleep(0.5)
    finally:
        listener.close()
        attacker.close()
        companion.wait(60)
        assert sim.stop() == 0
    link = json.loads((tmp_path / "companion.run.json").read_text())["link"]
    assert link.get("vehicle 0: SETUP_SIGNING sent", 0) >= 1, link
    signing = json.loads(manifest.read_text())["vehicles"][0]["signing"]
    assert signing["setup"] == 1 and signing["accepted"] > 0 and signing["unsigned"] == 20
