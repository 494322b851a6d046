"""Local NED <-> latitude/longitude about a reference (the SITL's mission items and GPS)."""

from hypothesis import given
from hypothesis import strategies as st

from sitl.geo import GeoReference

REF = GeoReference(47.397742, 8.545594, 488.0)
offset = st.floats(-5000.0, 5000.0, allow_nan=False)


@given(offset, offset)
def test_to_local_inverts_to_global_within_a_millimetre(north, east):
    lat, lon = REF.to_global(north, east)
    n, e = REF.to_local(lat, lon)
    assert abs(n - north) < 1e-3 and abs(e - east) < 1e-3


def test_one_arc_second_north_is_about_thirty_metres():
    n, e = REF.to_local(REF.lat_deg + 1.0 / 3600.0, REF.lon_deg)
    assert 30.8 < n < 31.0 and abs(e) < 1e-6
