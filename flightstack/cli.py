"""`flightstack run CONFIG.toml`: the companion computer flying the scenario's vehicles.

    flightstack run configs/scenarios/formation3.toml
    flightstack run x.toml --connect udpin://0.0.0.0:14540 --mocap udpin://0.0.0.0:14620
    flightstack run x.toml --log runs/x/companion.csv
    flightstack run configs/scenarios/swing1.toml --controller sliding_mode
    flightstack wrench configs/scenarios/tether3.toml --out runs/wrench3
    flightstack check x.toml                 validate a scenario file whole (exit 2 naming what is wrong)
    flightstack schema                       the [companion] table's JSON Schema
    flightstack compile                      build the estimator's kernels ahead of time (else numba's cache)

Exit code 0 when every vehicle landed, 1 when one failed, 2 on a bad
configuration or when stopped (Ctrl-C / SIGTERM) before the end.
"""

from __future__ import annotations

import argparse
import gc
import json
import signal
import sys
from dataclasses import replace
from pathlib import Path

from flightstack import config


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="flightstack", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="fly a scenario")
    run.add_argument("config", type=Path)
    run.add_argument("--connect", action="append", metavar="URL", help="one per vehicle, in order (default: PX4 ports)")
    run.add_argument("--mocap", metavar="URL", help="motion-capture stream (default udpin://127.0.0.1:14620)")
    run.add_argument("--log", type=Path, metavar="CSV", help="estimates and references, for the report")
    run.add_argument("--manifest", type=Path, metavar="JSON",
                     help="write the run manifest here at the end (resolved configuration, method, outcome)")
    run.add_argument("--timeout", type=float, default=1e9, metavar="S", help="give up after S wall seconds")
    run.add_argument("--signing-key", type=Path, metavar="FILE",
                     help="MAVLink 2 signing with this key file (default: the scenario's [security] signing_key_file)")
    run.add_argument("--controller", metavar="METHOD",
                     help="fly the mission's method METHOD: paper 001's correction, hierarchical, sliding_mode "
                          "(swing); paper 003's compensated, uncompensated, compensated_unfiltered (manipulator)")
    analysis = sub.add_parser("wrench", help="tension margin and carriable mass of a transport scenario (paper 000)")
    analysis.add_argument("config", type=Path)
    analysis.add_argument("--out", type=Path, metavar="DIR", help="write wrench_*.png and wrench.json there")
    sub.add_parser("schema", help="print the JSON Schema of the [companion] table")
    check = sub.add_parser("check", help="validate a scenario file and exit (0: valid, 2: not)")
    check.add_argument("config", type=Path)
    sub.add_parser("compile", help="build the estimator's kernels ahead of time (else fill numba's cache)")
    args = parser.parse_args(argv)
    if args.command == "wrench":
        return wrench_command(args.config, args.out)
    if args.command == "schema":
        print(json.dumps(config.schema(), indent=1))
        return 0
    if args.command == "check":
        try:
            config.load(args.config)
        except config.ConfigError as exc:
            print(f"flightstack: configuration error: {exc}", file=sys.stderr)
            return 2
        return 0
    from flightstack.kernels import compile_kernels, ready_kernels

    if args.command == "compile":
        print(f"flightstack: {compile_kernels()}", flush=True)
        return 0
    from flightstack import manifest  # the loop (and its link, filter, missions) only for a run
    from flightstack.node import Companion

    try:
        cfg = config.load(args.config, args.connect, args.mocap)
        if args.controller:
            cfg = config.with_method(cfg, args.controller)
        if args.signing_key:
            cfg = replace(cfg, signing_key_file=config.signing_key_path(args.signing_key, "--signing-key"))
        print(f"flightstack: {ready_kernels()}", flush=True)
        companion = Companion(cfg, args.log)
    except (config.ConfigError, ValueError) as exc:
        print(f"flightstack: configuration error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"flightstack: cannot open the links: {exc}", file=sys.stderr)
        return 2
    stop = {"flag": False}
    signal.signal(signal.SIGTERM, lambda s, f: stop.update(flag=True))
    signal.signal(signal.SIGINT, lambda s, f: stop.update(flag=True))
    print(f"flightstack: {cfg.name}: {cfg.n_vehicles} vehicle(s) on {', '.join(cfg.connections)}"
          f"{', mocap ' + cfg.mocap if cfg.mocap else ''}", flush=True)
    code = 2
    gc.freeze()  # what start-up built stays: the collector no longer scans it in flight
    try:
        code = companion.run(lambda: stop["flag"], args.timeout)
    finally:
        if args.manifest is not None:
            manifest.write(args.manifest, companion, args.config, code)
        for name, count in sorted(companion.link.counters.items()):
            if "ignored" not in name:
                print(f"flightstack: {name}: {count}", flush=True)
        for a in companion.agents:
            print(f"flightstack: vehicle {a.index} sysid {a.sys_id}: {a.phase.value}"
                  f"{' (' + a.failure + ')' if a.failure else ''}", flush=True)
        companion.close()
    return code


def wrench_command(path: Path, out: Path | None) -> int:
    from flightstack.missions.transport import wrench_report

    try:
        cfg = config.load(path, None, None)
    except (config.ConfigError, ValueError) as exc:
        print(f"flightstack: configuration error: {exc}", file=sys.stderr)
        return 2
    if cfg.mission.kind != "transport":
        print(f"flightstack: {path}: [companion.mission] kind is {cfg.mission.kind!r}, not \"transport\"", file=sys.stderr)
        return 2
    analysis = wrench_report.analyse(cfg.mission)
    wrench_report.print_analysis(cfg.name, analysis)
    if out is not None:
        wrench_report.write_outputs(out, cfg.name, analysis)
        print(f"flightstack: plots in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
