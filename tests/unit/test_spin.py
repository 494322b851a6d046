"""The short poll before a wait blocks (flightstack.link.spin, sitl.runtime.pacing.Spin): it
returns what comes while it polls, gives up after spin_s, and after polls that found nothing
blocks at once for 1, 2, 4 ... (at most SPIN_BACKOFF_MAX) waits."""

from __future__ import annotations

from flightstack.link import spin as companion_spin
from sitl.runtime import pacing


class Clock:
    def __init__(self, step_s: float = 1e-4):
        self.t, self.step_s = 0.0, step_s

    def __call__(self) -> float:
        self.t += self.step_s
        return self.t


class Link:
    """Readable from the n-th non-blocking poll on; records every call's timeout."""

    def __init__(self, ready_from_poll: int | None):
        self.ready_from_poll, self.polls, self.blocks = ready_from_poll, 0, []

    def ready(self, timeout_s: float) -> list[int]:
        if timeout_s > 0.0:
            self.blocks.append(timeout_s)
            return []
        self.polls += 1
        return [0] if self.ready_from_poll is not None and self.polls >= self.ready_from_poll else []


class Fleet:
    def __init__(self, link: Link):
        self.link = link

    def poll(self, timeout_s: float) -> int:
        return len(self.link.ready(timeout_s))


def test_the_companion_reads_what_comes_while_it_polls_without_blocking():
    s, link = companion_spin.Spin(spin_s=0.001), Link(ready_from_poll=4)
    assert s.ready(link.ready, 0.05, Clock()) == [0]
    assert link.blocks == [] and link.polls == 4 and s.backoff == 1


def test_the_companion_blocks_after_spin_s_and_backs_off_doubling_up_to_the_cap():
    s, link = companion_spin.Spin(spin_s=0.001), Link(ready_from_poll=None)
    clock = Clock()
    assert s.ready(link.ready, 0.05, clock) == [] and link.blocks == [0.05]
    assert 9 <= link.polls <= 12  # 1 ms of polls at 0.1 ms a clock reading
    skipped = []
    for _ in range(200):
        polls = link.polls
        s.ready(link.ready, 0.05, clock)
        skipped.append(link.polls == polls)  # blocked at once, without polling
    runs, n = [], 0
    for was_skipped in skipped:
        if was_skipped:
            n += 1
        else:
            runs.append(n)
            n = 0
    assert runs[:7] == [1, 2, 4, 8, 16, 32, 64] and set(runs[7:]) <= {companion_spin.SPIN_BACKOFF_MAX}
    s.skip = 0
    link.ready_from_poll = link.polls + 3  # traffic again, found by the poll: the back-off starts over
    assert s.ready(link.ready, 0.05, clock) == [0] and s.backoff == 1


def test_a_zero_timeout_never_polls_for_longer():
    s, link = companion_spin.Spin(), Link(ready_from_poll=None)
    assert s.ready(link.ready, 0.0, Clock()) == [] and link.polls == 1 and s.skip == 0


def test_the_sitl_polls_then_blocks_and_backs_off_the_same_way():
    s, link = pacing.Spin(spin_s=0.001), Link(ready_from_poll=3)
    clock = Clock()
    assert s.poll(Fleet(link), clock) and link.polls == 3
    quiet = Link(ready_from_poll=None)
    assert not s.poll(Fleet(quiet), clock) and (s.skip, s.backoff) == (1, 2)
    assert not s.poll(Fleet(quiet), clock) and s.skip == 0  # skipped: nothing polled
    polls = quiet.polls
    assert not s.poll(Fleet(quiet), clock) and quiet.polls > polls and (s.skip, s.backoff) == (2, 4)
    for _ in range(40):
        s.poll(Fleet(quiet), clock)
    assert s.backoff == pacing.SPIN_BACKOFF_MAX
