"""Port reservations: outside the kernel's ephemeral range, never the same block twice in one
process, never a block another process holds (however long its children take to bind), and a
dead holder's block free again at once."""

import socket
import subprocess
import sys
import textwrap

import pytest

from gcs.ports import FIRST_PORT, PortReservations, candidate_ranges, ephemeral_range, free_port_block

HOLDER = textwrap.dedent("""
    import sys
    from pathlib import Path
    from gcs.ports import PortReservations
    lock, base, size, n = sys.argv[1], *map(int, sys.argv[2:])
    print(PortReservations(Path(lock), [range(base, base + size)], start=0).block(n), flush=True)
    sys.stdin.readline()
""")


def test_ports_lie_outside_the_ephemeral_range():
    assert candidate_ranges((32768, 60999)) == [range(FIRST_PORT, 32768), range(61000, 65536)]
    assert candidate_ranges((1024, 65535)) == []
    with pytest.raises(RuntimeError, match="ephemeral"):
        PortReservations(None, [])  # type: ignore[arg-type]
    lo, hi = ephemeral_range()
    for _ in range(20):
        base = free_port_block(3)
        assert FIRST_PORT <= base and not any(lo <= p <= hi for p in range(base, base + 3))


def test_one_process_never_gets_a_block_twice(tmp_path):
    base = free_port_block(12)
    ports = PortReservations(tmp_path / "ports.lock", [range(base, base + 12)], start=0)
    blocks = [ports.block(n) for n in (3, 1, 4, 2)]
    spans = [set(range(b, b + n)) for b, n in zip(blocks, (3, 1, 4, 2))]
    assert sum(map(len, spans)) == len(set().union(*spans)) == 10


def test_a_bound_port_is_skipped(tmp_path):
    base = free_port_block(4)
    ports = PortReservations(tmp_path / "ports.lock", [range(base, base + 4)], start=0)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", base + 1))
        assert ports.block(2) == base + 2
        assert ports.block(2) == base + 2  # wrapped: this process's own block, still unbound
    assert ports.block(2) == base


def test_another_process_holds_its_block_until_it_exits(tmp_path):
    base = free_port_block(8)
    lock = tmp_path / "ports.lock"
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(lock), str(base), "8", "4"],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        held = int(holder.stdout.readline())
        assert held == base
        ports = PortReservations(lock, [range(base, base + 8)], start=0)
        for _ in range(3):  # the holder's block is never handed out, though nothing binds it
            assert ports.block(4) == base + 4
    finally:
        holder.communicate("\n", timeout=10)
    assert holder.returncode == 0
    assert ports.block(4) == base  # the holder's locks went with it
