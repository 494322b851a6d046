"""Where the error-state filter's numbers sit in its arrays (`eskf_kernels`, `eskf`).

The nominal state x = [p (3), v (3), q (4, w first), b_a (3), b_g (3)] (ENU world, FLU body);
the error covariance P over [dp, dv, dtheta, db_a, db_g]; IMU samples as rows [t_s, f (3,
specific force FLU), w (3, rates FLU)].
"""

STATE_SIZE = 16
P_, V_, Q_, BA_, BG_ = 0, 3, 6, 10, 13
ERROR_SIZE = 15
IMU_ROW = 7  # t_s, f (3), w (3)
#: the error state's positions that a pose measures: dp and dtheta
MEASURED = (0, 1, 2, 6, 7, 8)
