"""`gcs demo`: start the SITL with N vehicles and fly each with a scripted MAVSDK session.

Arm, take off, hover, land, as an operator would with MAVSDK against PX4. The
SITL runs as its own process (`python -m sitl run`, free loopback ports); each
vehicle gets its own MAVSDK instance on its API port, flown in parallel. The
timeline of what happened is printed and written to `REPORT_DIR/summary.json`.
"""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.action import Action
from mavsdk.plugins.telemetry import Telemetry

from gcs.ports import sitl_port_bases
from gcs.processes import spawn, stop, wait_until_running
from gcs.progress import StatusLine

HOVER_S = 3.0


@dataclass
class FlightLog:
    sys_id: int
    events: list[tuple[float, str]] = field(default_factory=list)
    max_relative_alt_m: float = 0.0
    ok: bool = False
    error: str = ""

    def note(self, t0: float, text: str) -> None:
        self.events.append((round(time.monotonic() - t0, 2), text))


def _wait(predicate, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def fly_one(port: int, log: FlightLog, t0: float) -> None:
    """Connect MAVSDK to one vehicle and fly arm / takeoff / hover / land."""
    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = mavsdk.first_autopilot(10.0)
        if system is None:
            raise RuntimeError("no autopilot discovered")
        log.note(t0, f"discovered system {system.get_system_id()}")
        tel, action = Telemetry(system), Action(system)
        if not _wait(tel.health_all_ok, 15.0):
            raise RuntimeError("health never all OK")
        log.note(t0, "health all OK")
        action.arm()
        log.note(t0, "armed")
        target = action.get_takeoff_altitude()
        action.takeoff()
        log.note(t0, f"takeoff to {target:.1f} m commanded")
        if not _wait(lambda: tel.position().relative_altitude_m > target - 0.2, 20.0):
            raise RuntimeError("takeoff altitude not reached")
        log.note(t0, f"reached {tel.position().relative_altitude_m:.2f} m, mode {tel.flight_mode().name}")
        end = time.monotonic() + HOVER_S
        while time.monotonic() < end:
            log.max_relative_alt_m = max(log.max_relative_alt_m, tel.position().relative_altitude_m)
            time.sleep(0.1)
        log.note(t0, f"hovered {HOVER_S:g} s at {tel.position().relative_altitude_m:.2f} m")
        action.land()
        log.note(t0, "land commanded")
        if not _wait(lambda: not tel.armed(), 30.0):
            raise RuntimeError("did not land and disarm")
        log.note(t0, f"landed and disarmed at {tel.position().relative_altitude_m:.2f} m")
        log.ok = True
    except Exception as exc:  # noqa: BLE001 - reported in the summary
        log.error = f"{type(exc).__name__}: {exc}"
        log.note(t0, f"failed: {log.error}")
    finally:
        mavsdk.destroy()


def run_demo(n_vehicles: int, report_dir: Path, speedup: float = 1.0) -> int:
    onboard_bind, onboard_remote, gcs_bind, gcs_remote, mocap_bind, mocap_remote = sitl_port_bases(n_vehicles)
    report_dir.mkdir(parents=True, exist_ok=True)
    sitl_log = report_dir / "sitl.log"
    cmd = [
        sys.executable, "-m", "sitl", "run", "--vehicles", str(n_vehicles), "--speedup", f"{speedup:g}",
        "--onboard-bind-base", str(onboard_bind), "--onboard-remote-base", str(onboard_remote),
        "--gcs-bind-base", str(gcs_bind), "--gcs-remote-port", str(gcs_remote),
        "--mocap-bind-port", str(mocap_bind), "--mocap-remote-port", str(mocap_remote),
    ]
    print(f"gcs demo: starting {' '.join(cmd[1:])}", flush=True)
    with open(sitl_log, "w") as out:
        sitl = spawn(cmd, stdout=out, stderr=subprocess.STDOUT)
    logs = [FlightLog(i + 1) for i in range(n_vehicles)]
    try:
        try:
            wait_until_running(sitl, sitl_log, StatusLine(), "gcs demo: ")
        except RuntimeError as exc:
            print(exc, file=sys.stderr)
            return 1
        t0 = time.monotonic()
        threads = [threading.Thread(target=fly_one, args=(onboard_remote + i, logs[i], t0)) for i in range(n_vehicles)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        stop(sitl)
    ok = all(log.ok for log in logs)
    print("gcs demo: what happened (wall seconds since the SITL started)")
    for log in logs:
        print(f"  vehicle sysid {log.sys_id}: {'OK' if log.ok else 'FAILED ' + log.error}")
        for t, text in log.events:
            print(f"    {t:6.2f} s  {text}")
    for line in sitl_log.read_text().splitlines():
        if line.startswith("sitl: stopped") or "rejected" in line:
            print(f"  {line}")
    summary = {"scenario": "demo", "vehicles": [asdict(log) for log in logs], "ok": ok, "sitl_exit_code": sitl.returncode}
    (report_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    print(f"gcs demo: {'all vehicles flew' if ok else 'FAILED'}; report in {report_dir / 'summary.json'}")
    return 0 if ok and sitl.returncode == 0 else 1
