#!/usr/bin/env bash
# Regenerates the screenshots in this directory: recorded teams opened in the real Rerun viewer
# (the rerun-sdk wheel's `rerun`) on a virtual screen, captured once it has rendered.
#
#   apt-get install -y xvfb imagemagick xdotool libgl1-mesa-dri mesa-vulkan-drivers   # once
#   docs/screenshots/take.sh        # from anywhere, in the project's venv; ~3 minutes
#
# field.png: `team-planner sim --record` (the default play scenario, 6 against 6), at the first contact or rule
# violation (its red ring) or, without one, at the end; flow.png: the `crossing` scenario recorded by
# `team-planner record --flow-field 0` next to the sim (both on a `team-planner router`). The
# viewer draws with mesa's llvmpipe under Xvfb (with Composite: a plain Xvfb shows a black window).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true' EXIT
# Rerun's analytics and telemetry off, as recorder/__init__.py does it; its config dirs throwaway
export CI=1 TELEMETRY_ENABLED=false XDG_CONFIG_HOME="$work/config" XDG_DATA_HOME="$work/data"
screen=":${SCREEN_NUMBER:-57}"
port=${ROUTER_PORT:-7591}
load_s=${LOAD_S:-30}  # llvmpipe is slow: the viewer loads and lays out a file in ~20 s

# (a sim whose robots foul exits 1: no matter for a picture)
team-planner sim --record "$work/field.rrd" --duration 10 --quiet > "$work/sim-field.log" || true
team-planner router --listen "tcp/127.0.0.1:$port" > "$work/router.log" 2>&1 &
router=$!
sleep 3
team-planner record --out "$work/flow.rrd" --flow-field 0 --connect "tcp/127.0.0.1:$port" --duration 60 \
    > "$work/record.log" 2>&1 &
recorder=$!
sleep 5
team-planner sim --scenario crossing --duration 8 --quiet --connect "tcp/127.0.0.1:$port" > "$work/sim-flow.log" || true
sleep 2
kill -INT "$recorder"
wait "$recorder" || true
kill "$router"

# where on the compact time panel's slider (x px, 1920 px wide window) to show: the first
# contact or rule violation + 0.3 s, or nowhere (the viewer opens at the end)
click_x() {
    python - "$1" <<'PY'
import sys
from recorder.review import load_recording
from team_planner.protocol import CONTACT_KINDS
data, _ = load_recording(sys.argv[1])
events = data["/events"]["TextLog:text"]
end = data["/world/ours"]["Points2D:positions"].time_s.max()
contacts = [t for t, text in zip(events.time_s, events.values) if text.split()[0] in CONTACT_KINDS]
print(round(306 + (contacts[0] + 0.3) / end * 1406) if contacts else "")
PY
}

Xvfb "$screen" -screen 0 1920x1080x24 -extension Composite > "$work/xvfb.log" 2>&1 &
sleep 2
for name in field flow; do
    x=$(click_x "$work/$name.rrd")
    DISPLAY="$screen" setsid rerun --port auto --window-size 1920x1080 "$work/$name.rrd" > "$work/rerun-$name.log" 2>&1 &
    viewer=$!
    sleep "$load_s"
    if [ -n "$x" ] && [ "$name" = field ]; then
        # a time on the slider, then pause (the viewer plays from there); llvmpipe takes seconds a frame
        DISPLAY="$screen" xdotool mousemove "$x" 1064 click 1 sleep 4 mousemove 26 1064 click 1 sleep 1 mousemove 900 500
        sleep 10
    fi
    DISPLAY="$screen" import -window root "$work/$name-full.png"
    kill -- -"$viewer"
    wait "$viewer" || true
    convert "$work/$name-full.png" -resize 1280x -colors 192 "$here/$name.png"
done
ls -l "$here"/*.png
