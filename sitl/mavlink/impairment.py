"""A seeded model of an imperfect network link, one direction, on simulated time.

`[network.impairment]` (docs/faults.md, "Link impairment") says what the network between two
processes does to each datagram, per link and direction: lose it, deliver it twice, delay it
(a fixed delay plus a uniform jitter, which reorders), let it overtake the ones before it
(netem's "reorder": it skips the delay), and limit the bandwidth (each datagram's bytes take
their time on the link, queued behind the ones before; one that would queue longer than
`queue_ms` is dropped). Every draw comes from the link's own `numpy.random.Generator`, in the
order the datagrams are offered, and every delay is measured on the simulated clock: in
lockstep the same scenario and seed give the same fates, run after run.

The same model is in `flightstack` (flightstack/link/impairment.py), word for word below this
docstring: the processes share no code. Each applies the directions it receives (the
companion: what the SITL sends it; the SITL: the rest), so that in lockstep the clocks stay
joined whatever the network does (the stamp of a datagram is seen when it arrives; what it
carries is delivered when the model says).
"""

from __future__ import annotations

import heapq
from collections import Counter
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

T = TypeVar("T")
TAG = 0x6E6574  # "net": the links' draws apart from everything else the scenario's seed drives
DIRECTIONS = ("to_companion", "from_companion", "to_gcs", "from_gcs", "mocap")


@dataclass(frozen=True)
class LinkModel:
    """One direction of one link (the fields of a `[network.impairment.*]` table)."""

    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    bandwidth_kbps: float = 0.0  # 0: unlimited
    queue_ms: float = 1000.0

    @property
    def active(self) -> bool:
        return any((self.loss, self.duplicate, self.reorder, self.delay_ms, self.jitter_ms, self.bandwidth_kbps))


class Impairment(Generic[T]):
    """offer(item, size, t_us) each datagram as it is sent (or arrives); due(t_us) what the far
    end has by then, in arrival order. counts: offered, lost, duplicated, reordered, overflowed."""

    def __init__(self, model: LinkModel, rng: np.random.Generator):
        self.model = model
        self.rng = rng
        self.counts: Counter[str] = Counter()
        self._held: list[tuple[int, int, T]] = []  # (release time [us], order offered, item)
        self._order = 0
        self._link_free_us = 0  # when the link has sent what is queued on it (bandwidth)

    def offer(self, item: T, size_bytes: int, t_us: int) -> None:
        """Before simulated time starts (t_us <= 0) the network is perfect: in lockstep the
        processes join with the clock stopped, and how long that takes (beacons on the wall
        clock) must not change the draws."""
        m, rng = self.model, self.rng
        if t_us <= 0:
            heapq.heappush(self._held, (t_us, self._order, item))
            self._order += 1
            return
        self.counts["offered"] += 1
        if m.loss and rng.random() < m.loss:
            self.counts["lost"] += 1
            return
        copies = 2 if m.duplicate and rng.random() < m.duplicate else 1
        self.counts["duplicated"] += copies - 1
        sent_us = t_us
        if m.bandwidth_kbps:
            start_us = max(t_us, self._link_free_us)
            if start_us - t_us > m.queue_ms * 1000.0:
                self.counts["overflowed"] += 1
                return
            self._link_free_us = sent_us = start_us + int(round(size_bytes * 8000.0 / m.bandwidth_kbps))
        for _ in range(copies):
            delay_ms = m.delay_ms + (m.jitter_ms * rng.random() if m.jitter_ms else 0.0)
            if m.reorder and rng.random() < m.reorder:
                self.counts["reordered"] += 1
                delay_ms = 0.0
            heapq.heappush(self._held, (sent_us + int(round(delay_ms * 1000.0)), self._order, item))
            self._order += 1

    def due(self, t_us: int) -> list[T]:
        held, out = self._held, []
        while held and held[0][0] <= t_us:
            out.append(heapq.heappop(held)[2])
        return out

    @property
    def held(self) -> int:
        return len(self._held)


def seeded(model: LinkModel, seed: int, direction: str, k: int) -> Impairment | None:
    """Link k's impairment in that direction, with draws of its own; None for a perfect link."""
    if not model.active:
        return None
    return Impairment(model, np.random.default_rng(np.random.SeedSequence([seed, TAG, DIRECTIONS.index(direction), k])))
