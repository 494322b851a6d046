"""`gcs`: the operator's tooling.

    gcs run CONFIG.toml --out DIR [--lockstep | --realtime]
        [--controller NAME | --compare] [--start-time UTC]
        SITL + companion on a scenario; DIR gets flight.tlog, truth.csv,
        companion.csv, summary.json and plots; for paper 001's swing scenarios
        (correction, hierarchical, sliding_mode) and paper 003's manipulator
        ones (compensated, uncompensated, compensated_unfiltered) --controller
        picks the method, --compare flies them all (DIR/<method>/,
        DIR/summary.json, DIR/table.md, overlaid plots); a lockstep tlog is
        stamped from the run's start (the wall clock, or --start-time, e.g.
        2026-01-01T00:00:00Z, for runs that must be byte-identical)
    gcs run CONFIG.toml --out DIR --autopilot px4 [--px4-speed K] [--px4-instance I]
        [--estimate mocap|autopilot]
        the same with real PX4 v1.16 SIH instances in place of the SITL (docs/px4.md)
    gcs run CONFIG.toml --out DIR --autopilot px4-hil [--px4-speed K] [--px4-instance I]
        real PX4 v1.16 autopilots flying the SITL's physics, payload and cables (docs/px4.md)
    gcs report DIR
        evaluate a flown run's folder again (its logs and manifests): print the
        figures summary.json holds, redraw the plots
    gcs config-docs [--out docs/configuration.md]
        the configuration reference, from the schemas in configs/schema/
    gcs demo [--vehicles N] [--speedup K] [--report DIR]
        start the SITL and fly every vehicle with a scripted MAVSDK session
"""

from __future__ import annotations

import argparse
import sys
from datetime import datetime
from pathlib import Path


def start_time(text: str) -> float:
    """Unix seconds from "2026-01-01T00:00:00Z" (a time zone is required) or from a number."""
    try:
        return float(text)
    except ValueError:
        pass
    try:
        when = datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is neither ISO 8601 nor Unix seconds") from None
    if when.tzinfo is None:
        raise argparse.ArgumentTypeError(f"{text!r} has no time zone (add Z for UTC)")
    return when.timestamp()


def run_command(args) -> int:
    import json

    from gcs.runner import compare_controllers, run_scenario

    if args.autopilot in ("px4", "px4-hil"):
        from gcs.px4_hil_run import run_px4_hil
        from gcs.px4_run import run_on_px4

        if args.compare or args.controller or args.pace == "lockstep":
            print(f"gcs run --autopilot {args.autopilot}: PX4 runs in real time (--px4-speed K), with the scenario's "
                  "own method: --lockstep, --controller and --compare do not apply", file=sys.stderr)
            return 2
        fly = run_on_px4 if args.autopilot == "px4" else run_px4_hil
        try:
            result = fly(args.config, args.out, args.timeout, speed=args.px4_speed,
                         instance_base=args.px4_instance, estimate=args.estimate)
        except RuntimeError as exc:  # PX4 absent, not ready, or the companion never flew: said, not a traceback
            print(f"gcs run --autopilot {args.autopilot}: {exc}", file=sys.stderr)
            return 1
        print(json.dumps(result.summary, indent=2))
        print(f"gcs run: report in {args.out}")
        return 0 if result.companion_exit_code == 0 and result.sitl_exit_code == 0 else 1
    if args.link_loss or args.link_jitter_ms or args.link_seed is not None:
        from gcs.link_overlay import write_link_overlay

        args.config = write_link_overlay(args.config, args.out, args.link_loss, args.link_jitter_ms, args.link_seed)
    if args.compare:
        summary = compare_controllers(args.config, args.out, args.pace or "lockstep", args.timeout,
                                      start_unix_s=args.start_time)
        print(summary["table"])
        print(f"gcs run: comparison in {args.out}")
        return 0 if all(c == {"sitl": 0, "companion": 0} for c in summary["exit_codes"].values()) else 1
    result = run_scenario(args.config, args.out, args.pace or "lockstep", args.timeout, controller=args.controller,
                          start_unix_s=args.start_time)
    print(json.dumps(result.summary, indent=2))
    print(f"gcs run: report in {args.out}")
    return 0 if result.companion_exit_code == 0 and result.sitl_exit_code == 0 else 1


def _remove_link_overlay(out_dir: Path) -> None:
    """A refused run leaves nothing behind: not the --link-loss overlay, nor the folder it made."""
    from gcs.link_overlay import LINK_FILE

    (out_dir / LINK_FILE).unlink(missing_ok=True)
    if out_dir.is_dir() and not any(out_dir.iterdir()):
        out_dir.rmdir()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="gcs", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="SITL + companion on a scenario, with logs, summary and plots")
    run.add_argument("config", type=Path)
    run.add_argument("--out", type=Path, required=True)
    pace = run.add_mutually_exclusive_group()
    pace.add_argument("--lockstep", dest="pace", action="store_const", const="lockstep",
                      help="simulated time waits for the companion's answers (the default)")
    pace.add_argument("--realtime", dest="pace", action="store_const", const="realtime",
                      help="simulated time runs with the wall clock (the scenario's [pace] mode is not used)")
    run.add_argument("--timeout", type=float, default=600.0, metavar="S", help="wall seconds before giving up")
    method = run.add_mutually_exclusive_group()
    method.add_argument("--controller", metavar="METHOD",
                        help="the mission's method (flightstack run --controller): paper 001's correction, "
                             "hierarchical, sliding_mode; paper 003's compensated, uncompensated, "
                             "compensated_unfiltered")
    method.add_argument("--compare", action="store_true", help="papers 001 and 003: fly every method and compare")
    run.add_argument("--start-time", type=start_time, metavar="UTC",
                     help="the instant a lockstep tlog counts simulated time from (ISO 8601, or Unix seconds); "
                          "default: the wall clock at the start")
    run.add_argument("--autopilot", choices=("sitl", "px4", "px4-hil"), default="sitl",
                     help="px4: real PX4 v1.16 SIH instances ($PX4_DIR or ../shared/px4) instead of the SITL; "
                          "px4-hil: real PX4 autopilots flying the SITL's physics (PX4's simulator interface) "
                          "(docs/px4.md)")
    run.add_argument("--px4-speed", type=float, default=1.0, metavar="K",
                     help="--autopilot px4: PX4_SIM_SPEED_FACTOR; px4-hil: the SITL's pace (PX4 follows in lockstep)")
    run.add_argument("--px4-instance", type=int, default=0, metavar="I",
                     help="the first PX4 instance number: ports 18570+I, 14580+I, ... (--autopilot px4)")
    run.add_argument("--estimate", choices=("mocap", "autopilot"), default="mocap",
                     help="--autopilot px4: the companion's pose source: PX4 SIH's ground truth as motion "
                          "capture, or PX4's own estimate (ODOMETRY)")
    run.add_argument("--link-loss", type=float, default=0.0, metavar="P",
                     help="the companion's links lose each datagram with probability P, both directions "
                          "([network.impairment], docs/faults.md)")
    run.add_argument("--link-jitter-ms", type=float, default=0.0, metavar="J",
                     help="... and delay each by a time uniform in [0, J] ms (simulated time)")
    run.add_argument("--link-seed", type=int, default=None, metavar="S",
                     help="the impaired links' draws (default: the scenario's seed)")
    report = sub.add_parser("report", help="evaluate a flown run's folder again and print its figures")
    report.add_argument("dir", type=Path)
    docs = sub.add_parser("config-docs", help="write the configuration reference from configs/schema/")
    docs.add_argument("--out", type=Path, default=Path("docs/configuration.md"))
    demo = sub.add_parser("demo", help="SITL + scripted MAVSDK flight of every vehicle")
    demo.add_argument("--vehicles", type=int, default=2)
    demo.add_argument("--speedup", type=float, default=1.0)
    demo.add_argument("--report", type=Path, default=Path("runs/demo"))
    args = parser.parse_args(argv)
    if args.command == "run":
        from gcs.processes import ConfigError, Interrupted, raise_on_signals

        raise_on_signals()
        try:
            return run_command(args)
        except ConfigError as exc:
            print(f"gcs run: {args.config}: refused, nothing started:\n{exc}", file=sys.stderr)
            _remove_link_overlay(args.out)
            return 2
        except Interrupted as exc:
            print(f"\ngcs run: interrupted by {exc}: every process stopped; what was flown is in {args.out} "
                  "(flight.tlog, logs, summary.json)", file=sys.stderr)
            return 128 + exc.signum
    if args.command == "report":
        import json

        from gcs.runner import evaluate

        print(json.dumps(evaluate(args.dir)[0], indent=2))
        return 0
    if args.command == "config-docs":
        from gcs.config_docs import write

        write(args.out)
        return 0
    if args.command == "demo":
        from gcs.demo import run_demo

        if not 1 <= args.vehicles <= 20:
            parser.error("--vehicles must be 1 .. 20 for the demo")
        return run_demo(args.vehicles, args.report, args.speedup)
    return 2


if __name__ == "__main__":
    sys.exit(main())
