"""What a ground station sees of a vehicle fault (docs/faults.md, "Vehicle faults"): a GNSS
outage in GPS_RAW_INT and, once the local position is invalid, in ESTIMATOR_STATUS."""

from __future__ import annotations

from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from tests.system.mavlink_udp import MavlinkUdp

ROOT = Path(__file__).resolve().parents[2]
HORIZONTAL = mavlink.ESTIMATOR_POS_HORIZ_REL | mavlink.ESTIMATOR_POS_HORIZ_ABS


def test_a_gnss_outage_is_on_the_wire(sitl, tmp_path):
    scenario = tmp_path / "gnss.toml"
    scenario.write_text(f'extends = "{ROOT / "configs" / "scenarios" / "square1.toml"}"\n'
                        '[params]\nEKF2_NOAID_TOUT = 1000000\n'
                        '[[faults]]\nkind = "gnss"\nt_s = 2.0\nduration_s = 3.0\n')
    sim = sitl(str(scenario), "--realtime")
    gcs = MavlinkUdp(bind=("127.0.0.1", sim.ports.gcs_remote))
    try:
        def fix(m):
            return m.get_type() == "GPS_RAW_INT" and m.fix_type
        first = gcs.wait_for(fix, 5.0)
        assert first is not None and first.fix_type == mavlink.GPS_FIX_TYPE_3D_FIX
        lost = gcs.wait_for(lambda m: fix(m) == mavlink.GPS_FIX_TYPE_NO_FIX, 5.0)
        assert lost is not None and lost.satellites_visible == 0 and lost.eph == 65535
        invalid = gcs.wait_for(lambda m: m.get_type() == "ESTIMATOR_STATUS" and not m.flags & HORIZONTAL, 5.0)
        assert invalid is not None and lost.time_usec < invalid.time_usec  # after EKF2_NOAID_TOUT
        back = gcs.wait_for(lambda m: fix(m) == mavlink.GPS_FIX_TYPE_3D_FIX, 5.0)
        assert back is not None and back.time_usec >= 5_000_000
        valid = gcs.wait_for(lambda m: m.get_type() == "ESTIMATOR_STATUS" and m.flags & HORIZONTAL == HORIZONTAL, 5.0)
        assert valid is not None
    finally:
        gcs.close()
