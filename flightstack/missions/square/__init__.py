"""The formation square: every vehicle keeps its offset from the formation's centre."""
