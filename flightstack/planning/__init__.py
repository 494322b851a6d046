"""Planning for cooperative transport (paper 000): wrench space, min-snap, tension distribution."""
