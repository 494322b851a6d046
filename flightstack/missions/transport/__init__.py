"""Paper 000: N vehicles carry one payload on cables along a min-snap plan."""
