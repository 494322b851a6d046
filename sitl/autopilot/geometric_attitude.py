"""Geometric attitude control on SO(3) (Lee, Leok, McClamroch, CDC 2010), selectable in
place of PX4's cascade by MC_ATT_CTRL = 2: the attitude loop of paper 001's hierarchical
controller (its ref. [21], gains K_R and K_Omega of §3).

With R the body (FRD) to world (NED) rotation, R_d the setpoint's:

    e_R     = 1/2 vee(R_d^T R - R^T R_d)
    e_Omega = Omega - R^T R_d Omega_d
    M       = -K_R e_R - K_Omega e_Omega + Omega x J Omega
              - J (hat(Omega) R^T R_d Omega_d - R^T R_d Omega_d')

K_R [N m/rad] and K_Omega [N m s/rad] per body axis (SO3_KR_*, SO3_KW_*), in physical
units as the paper gives them. Omega_d = Omega_d' = 0: the setpoint is an attitude only
(SET_ATTITUDE_TARGET without rates), so the feed-forward terms vanish (paper 001's
ERRATA: how Omega_d is formed changes its peaks by 5-8 %; this is the choice made here).
`update` returns the angular acceleration J^-1 (-K_R e_R - K_Omega e_Omega), which the
caller turns into torque with J alpha + Omega x J Omega, adding the gyroscopic term.
"""

from __future__ import annotations

from dataclasses import dataclass

from sitl.rotation import Quat, Vec3, dcm


@dataclass(frozen=True)
class GeometricAttitudeGains:
    k_R: Vec3  # SO3_KR_X/Y/Z [N m/rad]
    k_Omega: Vec3  # SO3_KW_X/Y/Z [N m s/rad]
    inertia: Vec3  # VEH_IXX/IYY/IZZ [kg m^2]


def attitude_error(q: Quat, q_d: Quat) -> Vec3:
    """e_R = 1/2 vee(R_d^T R - R^T R_d)."""
    R, Rd = dcm(q), dcm(q_d)
    E = [[sum(Rd[k][i] * R[k][j] for k in range(3)) for j in range(3)] for i in range(3)]  # R_d^T R
    return (0.5 * (E[2][1] - E[1][2]), 0.5 * (E[0][2] - E[2][0]), 0.5 * (E[1][0] - E[0][1]))


def geometric_attitude(q: Quat, rates_frd: Vec3, q_sp: Quat, g: GeometricAttitudeGains) -> Vec3:
    """The body angular acceleration [rad/s^2] of the law above, Omega_d = 0."""
    e_R = attitude_error(q, q_sp)
    return tuple((-g.k_R[i] * e_R[i] - g.k_Omega[i] * rates_frd[i]) / g.inertia[i] for i in range(3))
