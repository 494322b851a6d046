"""Where the error-state filter's numbers sit in its arrays, for the code around the kernels
(`eskf`), which must not import numba.

The nominal state x = [p (3), v (3), q (4, w first), b_a (3), b_g (3)] (ENU world, FLU body);
the error covariance P over [dp, dv, dtheta, db_a, db_g]; IMU samples as rows [t_s, f (3,
specific force FLU), w (3, rates FLU)]. The kernels (`eskf_kernels`) read no constant from here:
numba's cache notices a change to a kernel's own file only.
"""

STATE_SIZE = 16
P_, V_, Q_, BA_, BG_ = 0, 3, 6, 10, 13
IMU_ROW = 7  # t_s, f (3), w (3)
