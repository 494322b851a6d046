"""Paper 001: one vehicle carries a cable-suspended payload; the swing is estimated and the
reference corrected online to suppress it."""
