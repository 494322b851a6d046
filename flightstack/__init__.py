"""The companion computer: estimation, planning and control over MAVLink (see issue 3)."""
