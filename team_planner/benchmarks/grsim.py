"""``team-planner bench grsim``: the team against a real grSim, closed loop, on this machine.

grSim (RoboCup-SSL/grSim, built from its sources by ``../shared/tools/build-grsim.sh``; nothing
of it is in this repository) runs headless in a private network namespace whose only interface
is a loopback with multicast on and a route for 224.0.0.0/4, so its default vision multicast
(224.5.23.2:10020) never leaves the machine. ``team-planner sim --source ssl-vision
--vision-address 224.5.23.2:10020 --bridge grsim --bridge-address 127.0.0.1:20011`` runs in the
same namespace with ``--robots`` of grSim's eleven blue robots (the rest of ours stand, as
obstacles) and records the run; a client of sim's router reads the field the world model took
from grSim's geometry. It reports what sim says (frames/s, answered, latency, contacts, as
measured from grSim's own vision), the field, the vision world model's rejected geometry
packets (its log), and ``review`` of the recording (faults, undriven robots, closest approach).
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from team_planner.benchmarks.hosts import ip
from team_planner.benchmarks.soak import last_json
from team_planner.recorder.review import review

VISION = "224.5.23.2:10020"  # grSim's default vision multicast
COMMANDS = "127.0.0.1:20011"  # grSim's own command packets
START_S = 120.0


def run_grsim(grsim: str, seconds: float, robots: int, out_dir: str, tag: str) -> dict:
    """One closed-loop run (see the module): its figures."""
    ns, home, recording = f"{tag}-grsim", os.path.join(out_dir, "home"), os.path.join(out_dir, "grsim.rrd")
    os.makedirs(home, exist_ok=True)
    ip("netns", "add", ns)
    procs: list[subprocess.Popen] = []
    try:
        for args in (("link", "set", "lo", "up"), ("link", "set", "lo", "multicast", "on"),
                     ("route", "add", "224.0.0.0/4", "dev", "lo")):  # fmt: skip
            ip("-n", ns, *args)
        env = {**os.environ, "HOME": home, "QT_QPA_PLATFORM": "offscreen", "RERUN_ANALYTICS": "0",
               "PYTHONPATH": os.pathsep.join(sys.path)}  # fmt: skip
        with open(os.path.join(out_dir, "grsim.log"), "w") as log:
            procs.append(subprocess.Popen(["ip", "netns", "exec", ns, grsim, "-H"], stdout=log, stderr=log, env=env))
        time.sleep(2.0)  # grSim opens its sockets
        sim = [sys.executable, "-P", "-m", "team_planner", "sim", "--source", "ssl-vision", "--vision-address", VISION,
               "--bridge", "grsim", "--bridge-address", COMMANDS, "--robots", str(robots), "--duration", str(seconds),
               "--record", recording, "--quiet", "--json"]  # fmt: skip
        err_path = os.path.join(out_dir, "sim.err")
        with open(err_path, "w") as err:
            team = subprocess.Popen(["ip", "netns", "exec", ns, *sim], stdout=subprocess.PIPE, stderr=err, text=True,
                                    env=env)  # fmt: skip
            procs.append(team)
            field = _field_seen(team, ns, env)
            out, _ = team.communicate(timeout=seconds + START_S)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
        subprocess.run(["ip", "netns", "del", ns], capture_output=True, check=False)
    summary = last_json(out.splitlines()) or {}
    said = Path(err_path).read_text()
    reviewed = review(recording)
    frames = summary.get("frames", 0)
    return {
        "ok": summary.get("ok"), "frames": frames,
        "frames_per_s": round(frames / max(summary.get("wall_time_s", 0.0), 1e-9), 1),
        "answered_by_all": summary.get("frames_answered_by_all"), "latency_ms": summary.get("latency_ms"),
        "contacts": summary.get("contacts"), "contact_events": summary.get("contact_events", [])[:5],
        "field": field, "rejected_geometry": sum("geometry" in line and "reject" in line for line in said.splitlines()),
        "review": {k: reviewed.get(k) for k in ("verdict", "undriven", "faults", "frames", "complete")},
        "min_clearance_m": {v["name"]: v["min_clearance_m"] for v in reviewed.get("robots", {}).values()},
    }  # fmt: skip


def _field_seen(team: subprocess.Popen, ns: str, env: dict) -> dict | None:
    """The field of a world frame from sim's router, read by a client in the namespace."""
    first = team.stdout.readline()
    if not first.startswith("router:"):
        raise RuntimeError(f"team-planner sim did not start: {first.strip() or 'no output'}")
    endpoint = first.removeprefix("router:").strip()
    probe = ("import dataclasses, json; from team_planner.client import Team\n"
             f"with Team(connect=[{endpoint!r}]) as t:\n"
             f"    w = t.wait_world({START_S})\n"
             "    print(json.dumps(None if w is None else dataclasses.asdict(w.field)))")  # fmt: skip
    read = subprocess.run(["ip", "netns", "exec", ns, sys.executable, "-P", "-c", probe], capture_output=True,
                          text=True, env=env, timeout=START_S + 30, check=False)  # fmt: skip
    with contextlib.suppress(ValueError):
        return json.loads(read.stdout.strip().splitlines()[-1])
    return {"error": read.stderr.strip()[-300:]}


def main(args) -> int:
    if not os.access(args.grsim, os.X_OK):
        print(f"bench grsim: {args.grsim} is not an executable (build it: ../shared/tools/build-grsim.sh)",
              file=sys.stderr)  # fmt: skip
        return 2
    out_dir = args.out or f"/tmp/tp-grsim-{os.getpid()}"
    os.makedirs(out_dir, exist_ok=True)
    print(json.dumps(run_grsim(args.grsim, args.seconds, args.robots, out_dir, f"tpg{os.getpid() % 100000}")))
    return 0
