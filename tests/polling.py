"""Waiting on a condition in tests that drive real processes."""

from __future__ import annotations

import time


def wait_until(predicate, timeout_s: float, period_s: float = 0.05) -> bool:
    """True as soon as predicate() holds, False if it still does not after timeout_s."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(period_s)
    return predicate()
