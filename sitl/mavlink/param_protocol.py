"""The MAVLink parameter protocol of one vehicle: PARAM_REQUEST_LIST, _READ, _SET, PARAM_VALUE.

Integers go as PX4 sends them, bytewise (the int32's bytes in the float field). A set is
answered with the value the table holds (the old one if refused, with a STATUSTEXT saying
why; a value stored outside its advisory range with a STATUSTEXT warning) on every link, as
PX4 does. A set of a parameter that does not exist gets no PARAM_VALUE, as on PX4.

PARAM_REQUEST_LIST is answered to the requester only (a link's other ground stations do not
get its download), paced as PX4 paces it (measured on PX4 v1.16 SITL: ~600 parameters a
second) rather than in one burst a client's socket buffer would drop; a repeated request
restarts that requester's list instead of adding another.
"""

from __future__ import annotations

import struct
from collections import deque
from typing import Callable, Sequence

from pymavlink.dialects.v20 import common as mavlink

from sitl.autopilot.params import Parameters, ParamType, outside_range
from sitl.mavlink import inbound
from sitl.mavlink.inbound import Rejected, Rejection

_INT_PARAM_TYPES = {
    mavlink.MAV_PARAM_TYPE_UINT8, mavlink.MAV_PARAM_TYPE_INT8, mavlink.MAV_PARAM_TYPE_UINT16,
    mavlink.MAV_PARAM_TYPE_INT16, mavlink.MAV_PARAM_TYPE_UINT32, mavlink.MAV_PARAM_TYPE_INT32,
}


LIST_RATE_HZ = 600.0  # PARAM_VALUE per second of a list download


def int_to_bytewise_float(value: int) -> float:
    """PX4's bytewise parameter encoding: the int32's bytes read as a float32."""
    return struct.unpack("<f", struct.pack("<i", int(value)))[0]


def bytewise_float_to_int(value: float) -> int:
    return struct.unpack("<i", struct.pack("<f", value))[0]


def param_name(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return raw.split("\x00", 1)[0]


def printable(name: str) -> str:
    """A parameter id as it may be echoed back (STATUSTEXT): PX4's characters only, the rest
    as '?', so that a peer's garbage does not travel on to every ground station."""
    return "".join(c if c.isascii() and (c.isalnum() or c == "_") else "?" for c in name)


class ParameterProtocol:
    """reject(Rejected) counts a refused message; say(severity, text) sends a STATUSTEXT."""

    def __init__(self, sys_id: int, params: Parameters, reject: Callable[[Rejected], None],
                 say: Callable[[int, str], None]):
        self.sys_id = sys_id
        self.params = params
        self._reject = reject
        self._say = say
        self._listing: dict[tuple, deque[str]] = {}  # by (link, requester): the names left to send
        self._credit = 0.0  # PARAM_VALUEs a list download may send now
        self._t_us: int | None = None

    def value(self, name: str) -> mavlink.MAVLink_message:
        spec = self.params.spec(name)
        value = self.params[name]
        wire = int_to_bytewise_float(value) if spec.kind == ParamType.INT32 else float(value)
        return mavlink.MAVLink_param_value_message(
            name.encode(), wire, int(spec.kind), len(self.params), self.params.index(name)
        )

    def _for_us(self, m, what: str) -> bool:
        if inbound.targets_us(m.target_system, m.target_component, self.sys_id):
            return True
        self._reject(Rejected(Rejection.WRONG_TARGET, what))
        return False

    def request_list(self, link, m, requester) -> None:
        if self._for_us(m, "param list"):
            self._listing[(link, requester)] = deque(self.params.names)

    def tick(self, t_us: int) -> None:
        """Send the list downloads' share of this period."""
        dt_s = 0.0 if self._t_us is None else (t_us - self._t_us) * 1e-6
        self._t_us = t_us
        if not self._listing:
            self._credit = 0.0
            return
        self._credit = min(self._credit + dt_s * LIST_RATE_HZ, 8.0)
        while self._listing and self._credit >= 1.0:
            for (link, requester), names in list(self._listing.items()):
                link.send_to(requester, self.value(names.popleft()))
                if not names:
                    del self._listing[(link, requester)]
            self._credit -= 1.0

    def request_read(self, link, m) -> None:
        if not self._for_us(m, "param read"):
            return
        if m.param_index >= 0:
            if m.param_index >= len(self.params):
                return self._reject(Rejected(Rejection.INVALID_VALUE, "param index"))
            name = self.params.names[m.param_index]
        else:
            name = param_name(m.param_id)
            if self.params.spec(name) is None:
                return self._reject(Rejected(Rejection.INVALID_VALUE, f"unknown param {name}"))
        link.send(self.value(name))

    def set(self, links: Sequence, m) -> None:
        if not self._for_us(m, "param set"):
            return
        name = param_name(m.param_id)
        if self.params.spec(name) is None:
            self._reject(Rejected(Rejection.INVALID_VALUE, f"unknown param {name}"))
            return self._say(mavlink.MAV_SEVERITY_WARNING, f"Unknown parameter {printable(name)}")
        value = bytewise_float_to_int(m.param_value) if m.param_type in _INT_PARAM_TYPES else m.param_value
        refusal = self.params.set(name, value)
        if refusal is not None:
            self._reject(Rejected(Rejection.INVALID_VALUE, refusal))
            self._say(mavlink.MAV_SEVERITY_WARNING, refusal)
        elif (warning := outside_range(self.params.spec(name), value)) is not None:
            self._say(mavlink.MAV_SEVERITY_WARNING, warning)
        for lk in links:  # PX4 answers with the (possibly unchanged) value on every link
            lk.send(self.value(name))
