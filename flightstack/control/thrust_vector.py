"""Thrust vector -> attitude and collective thrust (paper 000 eq. 20).

With u = f_i R_i e3 the force the rotors must produce (world z-up frame) and the
desired heading psi_d, paper 000 eq. 20 gives

    theta_d = arctan((u_x cos psi_d + u_y sin psi_d) / u_z)
    phi_d   = arctan((u_x sin psi_d - u_y cos psi_d) cos theta_d / u_z)
    f_d     = u_z / (cos phi_d cos theta_d)

for R = Rz(psi) Ry(theta) Rx(phi) (the ZYX convention; ERRATA: eq. 18's printed
entries are wrong but its third column, used here, is right). The thrust is
normalised by the vehicle's VEH_THR_MAX.
"""

from __future__ import annotations

import math

from flightstack.control.base import VehicleParameters
from flightstack.geometry import quat_from_euler_zyx
from flightstack.topics import AttitudeThrust


def limit_tilt(u, tilt_max_rad: float, u_z_min: float) -> tuple[float, float, float]:
    """Keep the thrust vector within tilt_max of vertical and its vertical part above u_z_min
    (a tuple of floats: what `attitude_thrust` takes, at a fraction of a 3-array's cost)."""
    ux, uy, uz = (float(c) for c in u)
    uz = max(uz, u_z_min)
    horiz = math.hypot(ux, uy)
    limit = uz * math.tan(tilt_max_rad)
    if horiz > limit:
        ux, uy = ux * limit / horiz, uy * limit / horiz
    return ux, uy, uz


def attitude_thrust(u, psi_d: float, vehicle: VehicleParameters) -> AttitudeThrust:
    """Paper 000 eq. 20: force vector u [N] (ENU) and heading -> attitude setpoint and normalised thrust."""
    ux, uy, uz = u
    theta_d = math.atan((ux * math.cos(psi_d) + uy * math.sin(psi_d)) / uz)
    phi_d = math.atan((ux * math.sin(psi_d) - uy * math.cos(psi_d)) * math.cos(theta_d) / uz)
    f_d = uz / (math.cos(phi_d) * math.cos(theta_d))
    return AttitudeThrust(quat_from_euler_zyx(phi_d, theta_d, psi_d), f_d / vehicle.thrust_max_n)
