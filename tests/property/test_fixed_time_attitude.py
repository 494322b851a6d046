"""Paper 000's fixed-time attitude law compiled (`sitl.autopilot.fixed_time_attitude.fixed_time_step`)
against the same kernel interpreted (`py_func`, with the interpreted helpers): the same body
angular accelerations and the same filter state, bit for bit, over runs of periods from random
attitudes, rates, setpoints and gains (the filter's rate and acceleration limits reached and not)."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.autopilot.fixed_time_attitude import FixedTimeAttitudeGains, N_S, S_STARTED, fixed_time_step

unit = st.floats(-1.0, 1.0, allow_nan=False)
quat = st.tuples(unit, unit, unit, unit).filter(lambda q: sum(c * c for c in q) > 0.05).map(
    lambda q: tuple(c / math.sqrt(sum(v * v for v in q)) for c in q))
rates = st.tuples(*[st.floats(-6.0, 6.0)] * 3)
gains = st.builds(
    FixedTimeAttitudeGains, kp=st.floats(0.1, 200.0), kd=st.floats(0.1, 200.0), alpha1=st.floats(0.05, 0.95),
    beta1=st.floats(1.05, 3.0), filter_wn_rad_s=st.floats(1.0, 60.0), filter_zeta=st.floats(0.3, 1.5),
    filter_acc_max=st.tuples(*[st.floats(0.5, 400.0)] * 3), filter_rate_max=st.tuples(*[st.floats(0.2, 12.0)] * 3))


@settings(max_examples=200, deadline=None)
@given(gains, st.lists(st.tuples(quat, rates, quat), min_size=1, max_size=12))
def test_the_compiled_law_is_the_interpreted_one_bit_for_bit(g, periods):
    compiled, interpreted = np.zeros(N_S), np.zeros(N_S)
    for q, w, q_sp in periods:
        a = fixed_time_step(compiled, q, w, q_sp, g.packed, 0.004)
        b = fixed_time_step.py_func(interpreted, q, w, q_sp, g.packed, 0.004)
        assert a == b
        assert compiled.tobytes() == interpreted.tobytes()
    assert compiled[S_STARTED] == 1.0
