"""PX4's multicopter cascade for a whole fleet in one compiled call per control period.

Position P and velocity PID to an attitude and thrust setpoint (`position_control.position_step`,
PX4 `PositionControl.cpp`), attitude P to a body-rate setpoint (`attitude_control._rate_setpoint`,
`AttitudeControl.cpp`), rate PID (`attitude_control.rate_step`, `RateControl.cpp`), torque
(tau = I alpha + omega x I omega) and allocation (`allocation._allocate`), one row per vehicle.

Each autopilot's commander decides, in Python, what its cascade tracks this period (its
`CascadeRow`: a position setpoint, an OFFBOARD attitude or body rates) and which attitude law
flies it; `CascadeBank.run` then computes every requested row at once. A row whose law is not
PX4's (MC_ATT_CTRL 1-3) stops at the body-rate setpoint, and its autopilot runs that law and
the allocation itself. Interpreted (`cascade_fleet.py_func`) the kernel is the reference the
property tests hold the compiled one to.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sitl.autopilot.allocation import AirframeModel, _allocate
from sitl.autopilot.attitude_control import (AttitudeGains, RateGains, _rate_setpoint, rate_step,
                                             torque_from_acceleration)
from sitl.autopilot.position_control import N_PG, PositionGains, PositionSetpoint, position_step

#: what a row's cascade tracks this period (`CascadeBank.stage`)
IDLE, POSITION, ATTITUDE, RATES = 0, 1, 2, 3

#: a row of `CascadeBank.inputs`: the estimate, the setpoint, the position gains in force
IN_POS, IN_VEL, IN_Q, IN_RATES = 0, 3, 6, 10
IN_P_SP, IN_V_FF, IN_A_FF, IN_YAW, IN_YAWSPEED = 13, 16, 19, 22, 23  # POSITION (IN_YAWSPEED: ATTITUDE's too)
IN_Q_SP, IN_RATES_SP, IN_THRUST = 24, 28, 31  # ATTITUDE, RATES
IN_INTEGRATE = 32  # in the air: the rate integrators may grow
IN_PG = 33  # `PositionGains.packed`
N_IN = IN_PG + N_PG

#: a row of `CascadeBank.gains`: what the parameters give (`CascadeRow.set_gains`)
G_ATT_P, G_YAW_WEIGHT, G_RATE_MAX = 0, 3, 4
G_RATE_P, G_RATE_I, G_RATE_D, G_INT_LIM, G_DTERM_HZ, G_INERTIA = 7, 10, 13, 16, 17, 18
G_B, G_K, G_ARM, G_W_MIN, G_W_MAX, G_THRUST_MAX_N, G_DT = 21, 22, 23, 24, 25, 26, 27
N_G = 28

#: a row of `CascadeBank.state`: the loops' memory (NaN: none since the last reset)
S_VEL_INT, S_VEL_PREV, S_RATE_INT, S_RATE_LP, S_RATE_LP_PREV, S_LIMITED = 0, 3, 6, 9, 12, 15
N_S = 18

#: a row of `CascadeBank.outputs`
O_Q_SP, O_THRUST, O_RATES_SP, O_W = 0, 4, 5, 8
N_O = 12

_NAN3 = (math.nan, math.nan, math.nan)
_ZERO3 = (0.0, 0.0, 0.0)


@njit(cache=True)
def cascade_fleet(stage, px4_law, inputs, gains, state, outputs):
    """Every row whose stage is not IDLE: its setpoints, and with px4_law its rotor speed
    commands (written to outputs, the saturated axes to state); the stage is then IDLE."""
    for k in range(stage.shape[0]):
        s = stage[k]
        if s == IDLE:
            continue
        x, g, st, o = inputs[k], gains[k], state[k], outputs[k]
        q = (x[IN_Q], x[IN_Q + 1], x[IN_Q + 2], x[IN_Q + 3])
        rates = (x[IN_RATES], x[IN_RATES + 1], x[IN_RATES + 2])
        att_p = (g[G_ATT_P], g[G_ATT_P + 1], g[G_ATT_P + 2])
        rate_max = (g[G_RATE_MAX], g[G_RATE_MAX + 1], g[G_RATE_MAX + 2])
        if s == POSITION:
            q_sp, thrust = position_step(x[IN_POS:IN_POS + 3], x[IN_VEL:IN_VEL + 3], x[IN_P_SP:IN_P_SP + 3],
                                         x[IN_V_FF:IN_V_FF + 3], x[IN_A_FF:IN_A_FF + 3], x[IN_YAW],
                                         x[IN_PG:IN_PG + N_PG], st[S_VEL_INT:S_VEL_INT + 3],
                                         st[S_VEL_PREV:S_VEL_PREV + 3], g[G_DT])
            rates_sp = _rate_setpoint(q, q_sp, x[IN_YAWSPEED], att_p, rate_max, g[G_YAW_WEIGHT])
        elif s == ATTITUDE:
            q_sp = (x[IN_Q_SP], x[IN_Q_SP + 1], x[IN_Q_SP + 2], x[IN_Q_SP + 3])
            thrust = x[IN_THRUST]
            rates_sp = _rate_setpoint(q, q_sp, x[IN_YAWSPEED], att_p, rate_max, g[G_YAW_WEIGHT])
        else:
            q_sp, thrust = q, x[IN_THRUST]
            rates_sp = (x[IN_RATES_SP], x[IN_RATES_SP + 1], x[IN_RATES_SP + 2])
        o[O_Q_SP], o[O_Q_SP + 1], o[O_Q_SP + 2], o[O_Q_SP + 3] = q_sp
        o[O_THRUST] = thrust
        o[O_RATES_SP], o[O_RATES_SP + 1], o[O_RATES_SP + 2] = rates_sp
        if px4_law[k]:
            limited = (st[S_LIMITED] != 0.0, st[S_LIMITED + 1] != 0.0, st[S_LIMITED + 2] != 0.0)
            alpha = rate_step(rates, rates_sp, g[G_RATE_P:G_RATE_P + 3], g[G_RATE_I:G_RATE_I + 3],
                              g[G_RATE_D:G_RATE_D + 3], g[G_INT_LIM], g[G_DTERM_HZ], g[G_DT], x[IN_INTEGRATE] != 0.0,
                              limited, st[S_RATE_INT:S_RATE_INT + 3], st[S_RATE_LP:S_RATE_LP + 3],
                              st[S_RATE_LP_PREV:S_RATE_LP_PREV + 3])
            tau = torque_from_acceleration(alpha, rates, (g[G_INERTIA], g[G_INERTIA + 1], g[G_INERTIA + 2]))
            w0, w1, w2, w3, limited_rp, limited_y = _allocate(thrust, tau[0], tau[1], tau[2], g[G_B], g[G_ARM], g[G_K],
                                                              g[G_W_MIN], g[G_W_MAX], g[G_THRUST_MAX_N])
            o[O_W], o[O_W + 1], o[O_W + 2], o[O_W + 3] = w0, w1, w2, w3
            st[S_LIMITED] = st[S_LIMITED + 1] = 1.0 if limited_rp else 0.0
            st[S_LIMITED + 2] = 1.0 if limited_y else 0.0
        stage[k] = IDLE


class CascadeBank:
    """The fleet's cascade: inputs, gains, state and outputs, a row per vehicle."""

    def __init__(self, n: int):
        self.stage = np.zeros(n, dtype=np.int8)
        self.px4_law = np.zeros(n, dtype=np.bool_)
        self.inputs = np.zeros((n, N_IN))
        self.gains = np.zeros((n, N_G))
        self.state = np.zeros((n, N_S))
        self.outputs = np.zeros((n, N_O))
        for k in range(n):
            self.row(k).reset_position()
            self.row(k).reset_rates()

    def row(self, k: int) -> CascadeRow:
        return CascadeRow(self, k)

    def run(self) -> None:
        """Every row requested since the last run."""
        cascade_fleet(self.stage, self.px4_law, self.inputs, self.gains, self.state, self.outputs)


class CascadeRow:
    """One autopilot's row of a `CascadeBank`: what it asks of the cascade, and what it gets."""

    def __init__(self, bank: CascadeBank, k: int):
        self.bank, self.k = bank, k
        self._gains_in: PositionGains | None = None  # the position gains the row's inputs hold

    def set_gains(self, att: AttitudeGains, rate: RateGains, airframe: AirframeModel, dt_s: float) -> None:
        self.bank.gains[self.k] = (*att.p, att.yaw_weight, *att.rate_max, *rate.p, *rate.i, *rate.d, rate.int_lim,
                                   rate.dterm_cutoff_hz, *rate.inertia, airframe.b, airframe.k, airframe.d,
                                   airframe.w_min, airframe.w_max, airframe.thrust_max_n, dt_s)

    def reset_position(self) -> None:
        """The velocity integrator to zero, no previous velocity (PX4's reset on arming, OFFBOARD)."""
        st = self.bank.state[self.k]
        st[S_VEL_INT:S_VEL_INT + 3] = 0.0
        st[S_VEL_PREV:S_VEL_PREV + 3] = math.nan

    def reset_rates(self) -> None:
        st = self.bank.state[self.k]
        st[S_RATE_INT:S_RATE_INT + 3] = 0.0
        st[S_RATE_LP:S_RATE_LP_PREV + 3] = math.nan

    def position(self, est, sp: PositionSetpoint, g: PositionGains, integrate: bool, px4_law: bool) -> None:
        """Track sp (None entries: not held) with the position loops' gains g."""
        p = sp.position_ned
        p_sp = _NAN3 if p is None else tuple(math.nan if v is None else v for v in p)
        x = self.bank.inputs[self.k]
        x[:IN_PG] = (*est.position_ned_m, *est.velocity_ned_m_s, *est.q, *est.rates_frd_rad_s, *p_sp,
                     *(sp.velocity_ned or _ZERO3), *(sp.acceleration_ned or _ZERO3), sp.yaw, sp.yawspeed,
                     *est.q, *_ZERO3, 0.0, 1.0 if integrate else 0.0)
        if g is not self._gains_in:  # a mode's gains stay the same object while it lasts
            x[IN_PG:] = g.packed
            self._gains_in = g
        self._request(POSITION, px4_law)

    def attitude(self, est, q_sp, yawspeed_ff: float, thrust: float, integrate: bool, px4_law: bool) -> None:
        """Track the attitude q_sp (plus a yaw-rate feed-forward about NED z) at a collective thrust."""
        x = self.bank.inputs[self.k]
        x[:IN_P_SP] = (*est.position_ned_m, *est.velocity_ned_m_s, *est.q, *est.rates_frd_rad_s)
        x[IN_YAWSPEED] = yawspeed_ff
        x[IN_Q_SP:IN_PG] = (*q_sp, *_ZERO3, thrust, 1.0 if integrate else 0.0)
        self._request(ATTITUDE, px4_law)

    def rates(self, est, rates_sp, thrust: float, integrate: bool) -> None:
        """Track body rates at a collective thrust (always PX4's rate loop)."""
        x = self.bank.inputs[self.k]
        x[:IN_P_SP] = (*est.position_ned_m, *est.velocity_ned_m_s, *est.q, *est.rates_frd_rad_s)
        x[IN_RATES_SP:IN_PG] = (*rates_sp, thrust, 1.0 if integrate else 0.0)
        self._request(RATES, True)

    def _request(self, stage: int, px4_law: bool) -> None:
        self.bank.stage[self.k] = stage
        self.bank.px4_law[self.k] = px4_law

    def result(self) -> tuple[tuple[float, ...], float, tuple[float, ...], tuple[float, ...]]:
        """(attitude setpoint, collective thrust, body-rate setpoint, rotor speed commands [rad/s];
        the last only if PX4's law ran) of the last run."""
        o = self.bank.outputs[self.k].tolist()
        return tuple(o[O_Q_SP:O_Q_SP + 4]), o[O_THRUST], tuple(o[O_RATES_SP:O_RATES_SP + 3]), tuple(o[O_W:O_W + 4])

    @property
    def limited(self) -> tuple[bool, bool, bool]:
        """The axes the allocation saturated last period."""
        st = self.bank.state[self.k]
        return (bool(st[S_LIMITED]), bool(st[S_LIMITED + 1]), bool(st[S_LIMITED + 2]))

    @limited.setter
    def limited(self, axes: tuple[bool, bool, bool]) -> None:
        self.bank.state[self.k, S_LIMITED:S_LIMITED + 3] = axes
