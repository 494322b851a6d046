"""`gcs`: the operator's tooling.

    gcs demo [--vehicles N] [--speedup K] [--report DIR]
        start the SITL and fly every vehicle with a scripted MAVSDK session
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="gcs", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="SITL + scripted MAVSDK flight of every vehicle")
    demo.add_argument("--vehicles", type=int, default=2)
    demo.add_argument("--speedup", type=float, default=1.0)
    demo.add_argument("--report", type=Path, default=Path("runs/demo"))
    args = parser.parse_args(argv)
    if args.command == "demo":
        from gcs.demo import run_demo

        if not 1 <= args.vehicles <= 20:
            parser.error("--vehicles must be 1 .. 20 for the demo")
        return run_demo(args.vehicles, args.report, args.speedup)
    return 2


if __name__ == "__main__":
    sys.exit(main())
