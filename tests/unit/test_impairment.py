"""The link impairment model ([network.impairment]), both twins: the SITL's and the companion's.

Each property on a long seeded run: the share lost, duplicated and overtaking is the one asked
for (within 4 standard deviations of the binomial), every delay is inside [delay, delay +
jitter], bandwidth spaces datagrams by their size and a full queue drops, the same seed gives
the same fates, and before simulated time starts the link is perfect (lockstep joins with the
clock stopped).
"""

import math
from pathlib import Path

import numpy as np
import pytest

from flightstack.link import impairment as companion_twin
from sitl.mavlink import impairment as sitl_twin

TWINS = pytest.mark.parametrize("twin", [sitl_twin, companion_twin], ids=["sitl", "flightstack"])
N = 20_000
PERIOD_US = 4_000


def fly(twin, model, seed=1, n=N, size=100, first_us=PERIOD_US):
    """Offer n datagrams, one per period from first_us; returns (offered index, sent at, delivered at)."""
    imp = twin.Impairment(model, np.random.default_rng(seed))
    out = []
    t = first_us
    for k in range(n):
        imp.offer((k, t), size, t)
        out += [(i, sent, t) for i, sent in imp.due(t)]
        t += PERIOD_US
    while imp.held:
        out += [(i, sent, t) for i, sent in imp.due(t)]
        t += PERIOD_US
    return imp, out


def within_binomial(count, n, p):
    return abs(count - n * p) <= 4 * math.sqrt(n * p * (1 - p)) + 1


@TWINS
def test_loss_and_duplication_at_the_rates_asked(twin):
    imp, out = fly(twin, twin.LinkModel(loss=0.2, duplicate=0.05))
    delivered = {i for i, _, _ in out}
    assert within_binomial(N - len(delivered), N, 0.2)
    assert within_binomial(len(out) - len(delivered), len(delivered), 0.05)
    assert imp.counts["lost"] == N - len(delivered) and imp.counts["duplicated"] == len(out) - len(delivered)


@TWINS
def test_delays_inside_delay_plus_jitter_and_jitter_reorders(twin):
    _, out = fly(twin, twin.LinkModel(delay_ms=10.0, jitter_ms=20.0))
    late_ms = np.array([(got - sent) / 1000 for _, sent, got in out])
    assert late_ms.min() >= 10.0 and late_ms.max() <= 30.0 + PERIOD_US / 1000  # released at a period's end
    order = [i for i, _, _ in out]
    assert sorted(order) == list(range(N)) and order != list(range(N))


@TWINS
def test_reordered_datagrams_skip_the_delay(twin):
    imp, out = fly(twin, twin.LinkModel(delay_ms=40.0, reorder=0.1))
    on_time = sum(1 for _, sent, got in out if got == sent)
    assert on_time == imp.counts["reordered"] and within_binomial(on_time, N, 0.1)


@TWINS
def test_bandwidth_spaces_datagrams_by_size_and_a_full_queue_drops(twin):
    # 1000 bytes every 4 ms is 2000 kbit/s: a 1000 kbit/s link sends one per 8 ms, the queue grows
    imp, out = fly(twin, twin.LinkModel(bandwidth_kbps=1000.0, queue_ms=100.0), n=2000, size=1000)
    gaps = np.diff(sorted({got for _, _, got in out}))
    assert gaps.min() >= 8_000 - PERIOD_US
    assert within_binomial(imp.counts["overflowed"], 2000, 0.5)


@TWINS
def test_same_seed_same_fates_and_perfect_before_time_starts(twin):
    model = twin.LinkModel(loss=0.3, jitter_ms=15.0, duplicate=0.1)
    assert fly(twin, model, seed=7, n=3000)[1] == fly(twin, model, seed=7, n=3000)[1]
    assert fly(twin, model, seed=7, n=3000)[1] != fly(twin, model, seed=8, n=3000)[1]
    imp = twin.Impairment(model, np.random.default_rng(0))
    for k in range(100):
        imp.offer(k, 100, 0)  # the clock stopped at 0: lockstep waiting to be joined
    assert imp.due(0) == list(range(100)) and not imp.counts


@TWINS
def test_a_perfect_link_is_not_impaired(twin):
    assert twin.seeded(twin.LinkModel(), 1, "to_companion", 0) is None
    assert twin.seeded(twin.LinkModel(loss=0.1), 1, "to_companion", 0) is not None


def test_a_table_can_name_the_vehicles_whose_links_it_impairs(tmp_path):
    """[network.impairment.*] vehicles = [1]: only vehicle 1's links, in both processes."""
    from flightstack import config as companion_config
    from gcs.ports import sitl_port_bases
    from sitl.runtime.fleet import Fleet
    from sitl.scenario import load_scenario

    root = Path(__file__).resolve().parents[2]
    path = tmp_path / "lossy.toml"
    path.write_text(f'extends = "{root / "configs" / "scenarios" / "formation3.toml"}"\n'
                    "[network.impairment.to_companion]\nloss = 0.3\nvehicles = [1]\n"
                    "[network.impairment.from_companion]\nloss = 0.3\nvehicles = [1]\n"
                    "[network.impairment.mocap]\njitter_ms = 5.0\nvehicles = [1]\n")
    fleet = Fleet(load_scenario(path).on_ports(*sitl_port_bases(3)))
    try:
        assert sorted(fleet.impairments) == ["from_companion 1", "mocap 0"]  # mocap is no vehicle's link
    finally:
        fleet.close()
    cfg = companion_config.load(path)
    assert [cfg.impairment_of(i).loss for i in range(3)] == [0.0, 0.3, 0.0]
