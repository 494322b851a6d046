"""Paper 002: cable-driven aerial arms, a joint step (§3.1) and a rod carried by two (§3.2)."""
