"""`sitl run`: the physics process impersonating N PX4 autopilots.

    sitl run                          one default quadrotor, real time
    sitl run --vehicles 3             three, on a grid 2 m apart
    sitl run configs/scenarios/x.toml a scenario
    sitl run ... --speedup 5 | --lockstep | --unpaced | --realtime
    sitl compile                      compile the physics kernels into numba's cache
    sitl run x.toml --autopilot px4-hil   real PX4 processes fly the vehicles (docs/px4.md)
    sitl px4-params x.toml            the parameters PX4 needs to fly the scenario's airframes
    sitl check x.toml                 validate a scenario file whole (exit 2 naming what is wrong)
    sitl schema                       print the JSON Schema of a scenario file's world

Ctrl-C or SIGTERM stops cleanly (sockets closed, a summary printed).
"""

from __future__ import annotations

import argparse
import gc
import json
import signal
import sys
import time
from dataclasses import replace
from pathlib import Path

from sitl.mavlink.serial_link import parse_serial_url
from sitl.scenario import default_scenario, load_scenario, schema
from sitl.schema import ConfigError, load_scenario_file


COMPILING = ("sitl: loading the physics kernels (numba; the first run after an install or a change compiles "
             "them: one to two minutes on 2 cores, cached afterwards)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sitl", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run the SITL")
    run.add_argument("config", nargs="?", type=Path, help="scenario TOML (default: one default quadrotor)")
    run.add_argument("--vehicles", type=int, metavar="N", help="N copies of the first vehicle on a grid")
    pace = run.add_mutually_exclusive_group()
    pace.add_argument("--realtime", action="store_true", help="simulated time runs with the wall clock (default)")
    pace.add_argument("--lockstep", action="store_true", help="advance only when lockstep companions answered")
    pace.add_argument("--unpaced", action="store_true", help="as fast as possible")
    run.add_argument("--speedup", type=float, metavar="K", help="K times real time")
    run.add_argument("--lockstep-timeout", type=float, metavar="S",
                     help="wall seconds a lockstep companion may take to answer before it leaves lockstep")
    run.add_argument("--lockstep-idle", choices=("wait", "run"),
                     help="lockstep with no companion: wait (time frozen, default) or run at the speedup pace")
    run.add_argument("--autopilot", choices=("emulated", "px4-hil"),
                     help="emulated: this project's autopilots (default); px4-hil: a real PX4 per vehicle connects "
                          "to TCP --px4-sim-port-base + i (PX4 SITL with PX4_SIM_MODEL=none_iris, docs/px4.md)")
    run.add_argument("--px4-sim-port-base", type=int, metavar="PORT",
                     help="px4-hil: vehicle i's PX4 connects to PORT+i (4560: PX4 instance i)")
    run.add_argument("--duration", type=float, metavar="S", help="stop after S simulated seconds")
    run.add_argument("--seed", type=int)
    run.add_argument("--preflight", type=float, metavar="S", help="simulated seconds until the vehicles are armable")
    run.add_argument("--bind-host")
    run.add_argument("--remote-host")
    run.add_argument("--onboard-bind-base", type=int, metavar="PORT", help="offboard/API link of vehicle i binds PORT+i (14580)")
    run.add_argument("--onboard-serial", action="append", metavar="URL",
                     help="serial:///dev/ttyUSB0:921600: the onboard link of the next vehicle (0, 1, ...) on a serial "
                          "line instead of its UDP port (repeatable)")
    run.add_argument("--onboard-remote-base", type=int, metavar="PORT", help="... and sends to PORT+i (14540)")
    run.add_argument("--gcs-bind-base", type=int, metavar="PORT", help="GCS link of vehicle i binds PORT+i, a payload PORT+N (18570)")
    run.add_argument("--gcs-remote-port", type=int, metavar="PORT", help="every GCS link sends to PORT (14550)")
    run.add_argument("--mocap-bind-port", type=int, metavar="PORT", help="motion capture binds PORT (14610)")
    run.add_argument("--mocap-remote-port", type=int, metavar="PORT", help="... and sends to PORT (14620)")
    run.add_argument("--no-mocap", action="store_true", help="no motion-capture stream")
    run.add_argument("--truth-log", type=Path, metavar="CSV", help="write true states here (for evaluation only)")
    run.add_argument("--truth-log-rate", type=float, default=50.0, metavar="HZ")
    run.add_argument("--manifest", type=Path, metavar="JSON",
                     help="write the run manifest here at the end (resolved scenario, times, why it stopped)")
    params = sub.add_parser("px4-params", help="the PX4 parameters of each vehicle for --autopilot px4-hil")
    params.add_argument("config", nargs="?", type=Path, help="scenario TOML (default: one default quadrotor)")
    params.add_argument("--format", choices=("json", "env", "qgc"), default="json",
                        help="json (every vehicle), env (PX4_PARAM_NAME=VALUE lines, PX4's start-up reads them), "
                             "qgc (a QGroundControl parameter file)")
    params.add_argument("--vehicle", type=int, default=0, metavar="I", help="env, qgc: which vehicle (default 0)")
    sub.add_parser("compile", help="compile the physics kernels now (~50 s on a cold cache on 2 cores)")
    check = sub.add_parser("check", help="validate a scenario file and exit (0: valid, 2: not)")
    check.add_argument("config", type=Path)
    check.add_argument("--resolved", action="store_true",
                       help="print the file as read, its overlays resolved (JSON), when it is valid")
    sub.add_parser("schema", help="print the JSON Schema of a scenario file's world")
    return parser


def scenario_from_args(args):
    scenario = load_scenario(args.config) if args.config else default_scenario()
    if args.vehicles is not None:
        if not 1 <= args.vehicles <= 250:
            raise ConfigError(f"--vehicles = {args.vehicles} is out of range (allowed 1 .. 250)")
        scenario = scenario.with_vehicle_count(args.vehicles)
    pace = scenario.pace
    if args.speedup is not None:
        if not 0.01 <= args.speedup <= 1000.0:
            raise ConfigError(f"--speedup = {args.speedup:g} is out of range (allowed 0.01 .. 1000)")
        pace = pace.model_copy(update={"speedup": args.speedup, "mode": "lockstep" if args.lockstep else "speedup"})
    if args.lockstep_idle is not None:
        pace = pace.model_copy(update={"lockstep_idle": args.lockstep_idle})
    if args.lockstep_timeout is not None:
        if not 0.001 <= args.lockstep_timeout <= 60.0:
            raise ConfigError(f"--lockstep-timeout = {args.lockstep_timeout:g} is out of range (allowed 0.001 .. 60 s)")
        pace = pace.model_copy(update={"lockstep_timeout_s": args.lockstep_timeout})
    for flag in ("realtime", "lockstep", "unpaced"):
        if getattr(args, flag):
            pace = pace.model_copy(update={"mode": flag})
    sim = scenario.sim.model_copy(update={k: v for k, v in (
        ("duration_s", None if args.duration is None else max(0.0, args.duration)), ("seed", args.seed),
        ("preflight_s", None if args.preflight is None else max(0.0, args.preflight))) if v is not None})
    for url in args.onboard_serial or ():
        try:
            parse_serial_url(url)
        except ValueError as exc:
            raise ConfigError(f"--onboard-serial: {exc}") from None
    if args.onboard_serial:
        args.onboard_serial = tuple(args.onboard_serial)
    net = scenario.network.model_copy(update={k: getattr(args, k) for k in (
        "bind_host", "remote_host", "onboard_bind_base", "onboard_remote_base", "gcs_bind_base", "gcs_remote_port",
        "onboard_serial", "px4_sim_port_base") if getattr(args, k) is not None})
    mocap = scenario.mocap.model_copy(update={k: v for k, v in (
        ("bind_port", args.mocap_bind_port), ("remote_port", args.mocap_remote_port),
        ("enabled", False if args.no_mocap else None)) if v is not None})
    if args.autopilot is not None:
        sim = sim.model_copy(update={"autopilot": args.autopilot})
    if sim.autopilot == "px4-hil" and scenario.arm is not None:
        raise ConfigError("--autopilot px4-hil: the scenario's arm is commanded through this project's autopilot, "
                          "which PX4 in the loop replaces")
    if sim.autopilot == "px4-hil" and scenario.payload is not None and not scenario.payload_sys_id:
        # the payload's system id after the vehicles' (PX4's: instance + 1), not among them
        from sitl.autopilot.px4_hil import px4_sys_ids
        scenario = replace(scenario, payload_sys_id=max(px4_sys_ids(net.px4_sim_port_base, len(scenario.vehicles))) + 1)
    if sim.autopilot == "px4-hil" and pace.mode == "lockstep":
        # the companion talks to PX4, not to this process: PX4 locksteps with the physics instead
        pace = pace.model_copy(update={"mode": "speedup"})
    return replace(scenario, pace=pace, sim=sim, network=net, mocap=mocap)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "schema":
        print(json.dumps(schema(), indent=1))
        return 0
    if args.command == "check":
        try:
            load_scenario(args.config)
        except ConfigError as exc:
            print(f"sitl: configuration error: {exc}", file=sys.stderr)
            return 2
        if args.resolved:
            print(json.dumps(load_scenario_file(args.config)))
        return 0
    if args.command == "px4-params":
        return print_px4_params(args)
    # the runtime (numba, pymavlink, Pinocchio: ~1 s of imports) only for what runs it
    from sitl.runtime.kernels import compile_kernels

    if args.command == "compile":
        print(COMPILING, flush=True)
        print(f"sitl: {compile_kernels().describe()}", flush=True)
        return 0
    return run(args)


def print_px4_params(args) -> int:
    from sitl.autopilot.params import default_specs
    from sitl.autopilot.px4_hil import px4_params

    try:
        scenario = load_scenario(args.config) if args.config else default_scenario()
        if not 0 <= args.vehicle < len(scenario.vehicles):
            raise ConfigError(f"--vehicle = {args.vehicle} is out of range (allowed 0 .. {len(scenario.vehicles) - 1})")
    except ConfigError as exc:
        print(f"sitl: configuration error: {exc}", file=sys.stderr)
        return 2
    table = []
    for i, ve in enumerate(scenario.vehicles):
        defaults = {s.name: s.default for s in default_specs(ve.model, i + 1)}
        params, skipped = px4_params(ve.model, {**scenario.params, **ve.params}, defaults)
        table.append({"vehicle": i, "sysid": i + 1, "model": ve.model.name, "mass_kg": ve.model.mass_kg,
                      "max_thrust_n": ve.model.max_thrust_n, "params": params, "not_in_px4": skipped})
    if args.format == "json":
        print(json.dumps(table, indent=1))
        return 0
    chosen = table[args.vehicle]
    if args.format == "env":
        for name, value in chosen["params"].items():
            print(f"PX4_PARAM_{name}={value}")
        return 0
    print(f"# PX4 parameters of vehicle {args.vehicle} ({chosen['model']}) for sitl --autopilot px4-hil\n"
          "# MAV ID\tCOMPONENT ID\tPARAM NAME\tVALUE\t(TYPE)")
    for name, value in chosen["params"].items():
        kind = 6 if isinstance(value, int) else 9
        print(f"{chosen['sysid']}\t1\t{name}\t{value}\t{kind}")
    return 0


def run(args) -> int:
    from sitl.runtime import manifest, pacing
    from sitl.runtime.fleet import Fleet
    from sitl.runtime.hil_fleet import Px4HilFleet
    from sitl.runtime.kernels import compile_kernels

    stop = {"flag": False}
    try:
        scenario = scenario_from_args(args)
        if not 1.0 <= args.truth_log_rate <= 1000.0:
            raise ConfigError(f"--truth-log-rate = {args.truth_log_rate:g} is out of range (allowed 1 .. 1000 Hz)")
        print(COMPILING, flush=True)
        print(f"sitl: {compile_kernels().describe()}", flush=True)
        hil = scenario.sim.autopilot == "px4-hil"
        if hil:
            fleet = Px4HilFleet(scenario, args.truth_log, args.truth_log_rate,
                                say=lambda text: print(f"sitl: {text}", flush=True), should_stop=lambda: stop["flag"])
        else:
            fleet = Fleet(scenario, args.truth_log, args.truth_log_rate)
    except ConfigError as exc:
        print(f"sitl: configuration error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"sitl: cannot open the MAVLink ports: {exc}", file=sys.stderr)
        return 2

    def request_stop(signum, frame):
        stop["flag"] = True

    signal.signal(signal.SIGTERM, request_stop)
    signal.signal(signal.SIGINT, request_stop)
    net = scenario.network
    pace = scenario.pace
    print(f"sitl: scenario {scenario.name}: {len(scenario.vehicles)} vehicle(s), pace {pace.mode}"
          + (f" x{pace.speedup:g}" if pace.mode in ("speedup", "lockstep") else ""), flush=True)
    for i, ve in enumerate(scenario.vehicles):
        if hil:
            print(f"sitl: vehicle {i} {ve.model.name} at {ve.start_ned_m}: autopilot PX4 on TCP "
                  f"{net.bind_host}:{net.px4_sim_port_base + i} (waiting for it to connect; its MAVLink is PX4's)",
                  flush=True)
            continue
        print(
            f"sitl: vehicle {i} sysid {i + 1} {ve.model.name} at {ve.start_ned_m}: "
            + (f"onboard {net.onboard_serial[i]}, " if i < len(net.onboard_serial) else
               f"onboard {net.bind_host}:{net.onboard_bind_base + i} -> {net.onboard_remote_base + i}, ")
            + f"gcs {net.bind_host}:{net.gcs_bind_base + i} -> {net.gcs_remote_port}",
            flush=True,
        )
    if scenario.mocap.enabled:
        m = scenario.mocap
        print(f"sitl: mocap {net.bind_host}:{m.bind_port} -> {m.remote_port}, {m.rate_hz:g} Hz, "
              f"{m.position_noise_m * 1000:g} mm, latency {m.latency_s * 1000:g} ms", flush=True)
    # the instant on the machine's monotonic clock (CLOCK_MONOTONIC: every process's): `gcs run`
    # times the flight from it when the companion was started alongside
    print(f"sitl: running (monotonic clock {time.monotonic():.6f} s)", flush=True)
    gc.freeze()  # what start-up built stays: the collector no longer scans it (a full pass was ~0.1 s mid-flight)
    wall0 = time.perf_counter()
    try:
        pacing.run(fleet, pace, scenario.sim.duration_s, lambda: stop["flag"])
    finally:
        wall = time.perf_counter() - wall0
        sim_s = fleet.t_us * 1e-6
        if args.manifest is not None:
            reason = "stopped by a signal" if stop["flag"] else "duration reached"
            try:
                manifest.write(args.manifest, fleet, args.config, wall, reason)
            except (OSError, TypeError, ValueError) as exc:  # the links still close, the log still ends
                print(f"sitl: could not write the manifest {args.manifest}: {exc}", file=sys.stderr, flush=True)
        print(f"sitl: stopped at t = {sim_s:.3f} s simulated, {wall:.3f} s wall "
              f"(x{sim_s / wall if wall > 0 else 0:.2f})", flush=True)
        for i, link in enumerate(getattr(fleet, "px4_links", ())):
            c = link.counts
            print(f"sitl: vehicle {i}: PX4 lockstep: {c.sensors_sent} HIL_SENSOR sent, {c.answers} answers "
                  f"({c.repeated} repeated, {c.skipped} skipped, {c.unknown} unknown, {c.timeouts} timeouts), "
                  f"rejected {c.rejected}, ignored {dict(c.ignored)}", flush=True)
        for ep in fleet.endpoints:
            e = ep.link_errors()
            print(f"sitl: sysid {ep.sys_id}: rejected {e.total} (malformed {e.malformed}, wrong target "
                  f"{e.wrong_target}, invalid {e.invalid_value}, unsupported {e.unsupported}); "
                  f"ignored {dict(ep.ignored)}", flush=True)
            lat = manifest.latency_ms(ep.answers.latency_s)
            if lat:
                print(f"sitl: sysid {ep.sys_id}: telemetry-to-setpoint latency p50 {lat['p50']:.3f} ms "
                      f"p99 {lat['p99']:.3f} ms over {lat['answers']} answers", flush=True)
        fleet.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
