#!/usr/bin/env bash
# demo.sh BUILD_DIR: the most complete run of stage_planner there is today.
#
# The demo: the real VLP-16 capture (../shared/data/velodyne) summarised and
# decoded by stage_pcap, every shipped robot profile validated with --check,
# a broken profile rejected with every problem listed, the real
# stage_planner process on config/sim/replay.yaml under a stand-in for
# systemd (a python3 notify socket: READY=1, STATUS=, WATCHDOG=1) while
# stage_pcap replays the capture into its lidar_rx thread; then the main
# job: stage_sim runs the corridor_door_explore scenario in hil mode against
# a separate stage_planner process (VLP-16 packets over UDP, the base
# firmware over the UDP CAN tunnel, depth frames over UDP) with no route:
# the STAGE planner explores the corridor, the room and the loop passage on
# its own (docs/local_exploration.md, docs/global_planning.md), the door
# closes behind it while it is in the room, and on its way back it finds
# the door blocked before it reaches it, removes the pathway, re-plans and
# comes home by the loop; the run's report and pictures are written; the
# packets it sent are recorded as a pcap and summarised by stage_pcap.
# Outputs in BUILD_DIR/demo/: demo.log, capture_info.json, frames_veloview.txt,
# sim_corridor_door_explore/ (report.json, map_topdown.png,
# explored_volume.png, class_image.png, planner_stats.json,
# stage_planner.log, planner_map.ckpt, corridor_door_explore.pcap,
# corridor_door_explore_pcap_info.json).
set -euo pipefail

BUILD_DIR=${1:-build/release}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
if [ ! -x "$BUILD_DIR/bin/stage_planner" ]; then
  echo "demo: $BUILD_DIR/bin/stage_planner not found: build first (make build, or cmake --build $BUILD_DIR --target stage_planner)" >&2
  exit 1
fi
BUILD_DIR=$(cd "$BUILD_DIR" && pwd)   # absolute: NOTIFY_SOCKET must be an absolute path
BIN="$BUILD_DIR/bin/stage_planner"
PCAP_TOOL="$BUILD_DIR/bin/stage_pcap"
CAPTURE="$ROOT/../shared/data/velodyne/vlp16_veloview_90deg.pcap"
OUT="$BUILD_DIR/demo"
mkdir -p "$OUT"
LOG="$OUT/demo.log"
exec > >(tee "$LOG") 2>&1

echo "== stage_planner demo ($("$BIN" --version)) =="
echo "Shown: the real VLP-16 capture decoded, config validation, the service lifecycle with the"
echo "capture replayed into lidar_rx, and a hardware-in-the-loop exploration of corridor_door_explore"
echo "by the STAGE planner: local exploration, global re-positioning, the closed door found and"
echo "re-planned around, home (about 6 minutes of real time)."
echo

echo "== 0. the real VLP-16 capture (stage_pcap info / frames --convention veloview) =="
"$PCAP_TOOL" info "$CAPTURE" | tee "$OUT/capture_info.json"
"$PCAP_TOOL" frames "$CAPTURE" --convention veloview > "$OUT/frames_veloview.txt"
echo "frames: $(wc -l < "$OUT/frames_veloview.txt") (VeloView's reference: 52); frames 0, 2, 16, 51:"
sed -n '1p;3p;17p;52p' "$OUT/frames_veloview.txt"
echo

echo "== 1. validate every shipped profile (stage_planner --config FILE --check) =="
status=0
while IFS= read -r f; do
  if "$BIN" --config "$f" --check; then :; else
    echo "demo: $f is INVALID"; status=1
  fi
done < <(find "$ROOT/config" -name '*.yaml' | sort | while read -r f; do
  # stage_sim scenarios and route files are not robot profiles (stage_sim checks them).
  grep -qE '^(scenario|waypoints):' "$f" || echo "$f"; done)
echo

echo "== 2. a broken profile: every problem at once, exit code 2 =="
BAD="$OUT/broken.yaml"
cat > "$BAD" <<'YAML'
robot:
  type: boat
  radius: 0.5
threads:
  - {name: controller, policy: fifo, priority: 120}
  - {name: mapper}
process:
  mlockall: maybe
YAML
set +e
"$BIN" --config "$BAD" --check
code=$?
set -e
echo "exit code: $code (2 = configuration error)"
echo

echo "== 3. run on config/sim/replay.yaml under a stand-in systemd (WATCHDOG_USEC=2000000, as WatchdogSec=2),"
echo "      replaying the capture into its lidar_rx (127.0.0.1:2368/8308) at the recorded speed =="
set +e
python3 - "$BIN" "$ROOT/config/sim/replay.yaml" "$OUT/notify.sock" "$PCAP_TOOL" "$CAPTURE" <<'PY'
import os, signal, socket, subprocess, sys, time
binary, config, path, pcap_tool, capture = sys.argv[1:6]
if os.path.exists(path):
    os.unlink(path)
sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
sock.bind(path)
env = dict(os.environ, NOTIFY_SOCKET=path, WATCHDOG_USEC="2000000")
t0 = time.monotonic()
child = subprocess.Popen([binary, "--config", config], env=env)
print(f"demo: started pid {child.pid}, listening on {path}", flush=True)

def show(until, stop_on_exit=False):
    """Prints datagrams until `until`; with stop_on_exit, also once the child exited."""
    while True:
        left = until - time.monotonic()
        if left <= 0 or (stop_on_exit and child.poll() is not None):
            return
        sock.settimeout(min(left, 0.02) if stop_on_exit else left)
        try:
            msg = sock.recv(4096).decode()
        except socket.timeout:
            continue
        print(f"  notify +{time.monotonic() - t0:5.2f} s: " + " | ".join(msg.split("\n")), flush=True)

show(time.monotonic() + 1.0)
print("demo: stage_pcap replay --speed 1 into 127.0.0.1", flush=True)
replay = subprocess.Popen([pcap_tool, "replay", capture, "--to", "127.0.0.1", "--speed", "1"])
while replay.poll() is None:
    show(time.monotonic() + 0.25)
print(f"demo: replay finished with code {replay.returncode}", flush=True)
show(time.monotonic() + 0.5)
print("demo: sending SIGTERM", flush=True)
t_stop = time.monotonic()
child.send_signal(signal.SIGTERM)
show(time.monotonic() + 5.0, stop_on_exit=True)
code = child.wait(timeout=5)
stop_ms = 1000 * (time.monotonic() - t_stop)
sock.setblocking(False)
while True:  # datagrams sent just before the exit
    try:
        msg = sock.recv(4096).decode()
    except BlockingIOError:
        break
    print(f"  notify +{time.monotonic() - t0:5.2f} s: " + " | ".join(msg.split("\n")), flush=True)
print(f"demo: stage_planner exited with code {code} within {stop_ms:.0f} ms of SIGTERM", flush=True)
sock.close()
os.unlink(path)
sys.exit(0 if code == 0 and replay.returncode == 0 else 1)
PY
run=$?
set -e
echo

echo "== 4. hardware in the loop: stage_sim --scenario config/sim/corridor_door_explore.yaml --mode hil =="
SIM_OUT="$OUT/sim_corridor_door_explore"
rm -rf "$SIM_OUT"
set +e
"$BUILD_DIR/bin/stage_sim" --scenario "$ROOT/config/sim/corridor_door_explore.yaml" --mode hil \
  --report "$SIM_OUT" --pcap "$SIM_OUT/corridor_door_explore.pcap" --planner "$BIN"
sim=$?
set -e
echo "stage_sim exit code: $sim (0 = the mission ended on its own, no collision)"
if [ -f "$SIM_OUT/corridor_door_explore.pcap" ]; then
  echo "the packets stage_sim sent, recorded (stage_pcap info; replay them with stage_pcap replay):"
  "$PCAP_TOOL" info "$SIM_OUT/corridor_door_explore.pcap" | tee "$SIM_OUT/corridor_door_explore_pcap_info.json"
  echo
fi
if [ -f "$SIM_OUT/report.json" ]; then
  if ! python3 - "$SIM_OUT/report.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
print(f"report: {r.get('outcome', r['mission_state'])} (planner's mission: {r['mission_state']}), "
      f"{r['sim_time_s']:.1f} s, {r['distance_m']:.1f} m, "
      f"coverage {100 * r['coverage']:.1f} % of the {r['reachable_volume_m3']:.1f} m3 reachable "
      f"(explored {r['explored_volume_m3']:.1f} m3, walls' cells included), collisions {len(r['collisions'])}, "
      f"planner latency p50/p99/max {r['planner_latency_ms']['p50']:.2f}/"
      f"{r['planner_latency_ms']['p99']:.2f}/{r['planner_latency_ms']['max']:.2f} ms, "
      f"planner CPU {r['planner_cpu_s']:.2f} s")
for e in r['events']:
    react = e.get('reaction_s')
    react = f"{react:.2f} s" if isinstance(react, (int, float)) else "not seen"
    print(f"event: {e['name']} ({e['action']}) at {e['t_s']:.1f} s, map reaction {react}")
x = r.get('explore', {})
shown = ('repositioning', 'return_home', 'pathway_removed', 'replanned', 'home_reached', 'home_unreachable')
for e in x.get('events', []):
    if e['kind'] in shown:
        extra = (f", blockage at ({e['at'][0]:.1f}, {e['at'][1]:.1f}), {e['edges_removed']} G_G edges removed"
                 if e['kind'] == 'pathway_removed' else "")
        print(f"planner: {e['kind']} at {e['t_s']:.1f} s, robot at ({e['robot'][0]:.1f}, {e['robot'][1]:.1f}), "
              f"{e['distance_m']:.2f} m{extra} {('(' + e['detail'] + ')') if e['detail'] else ''}")
print(f"planner: {x.get('global_plans', 0)} global plans, {x.get('segments_blocked', 0)} blocked segments "
      f"({x.get('alternatives_found', 0)} detours), {x.get('pathways_removed', 0)} pathways removed, "
      f"G_G {x.get('global_nodes', 0)} nodes / {x.get('global_edges', 0)} edges")
a = r.get('map_accuracy')
if a:
    print(f"map accuracy: {100 * a['false_free_share']:.2f} % of the map's free voxels solid in the ground truth, "
          f"{100 * a['surface_free_share']:.2f} % of the ground truth's wall voxels mapped free")
d = r.get('depth')
if d:
    ok = d['sent_equals_received_plus_dropped']
    t = r.get('terrain_grid', {})
    print(f"depth: {d['frames_sent']} frames sent, {d['received']} received by stage_planner's depth thread, "
          f"{d['dropped']} dropped ({'sent = received + dropped' if ok else 'FRAMES UNACCOUNTED FOR'}); "
          f"grid at stop: {t.get('cells_flat', 0)} flat, {t.get('cells_rough', 0)} rough, "
          f"{t.get('cells_step', 0)} step, {t.get('cells_obstacle', 0)} obstacle cells")
    if not ok or d['received'] == 0:
        sys.exit(1)
# The demo's job: explored and home again.
if r.get('outcome') != 'complete' or r['collisions']:
    print("demo: the exploration did not end at home (outcome above)")
    sys.exit(1)
PY
  then
    sim=1
  fi
  echo "report directory: $SIM_OUT"
  echo "pictures: $SIM_OUT/map_topdown.png $SIM_OUT/explored_volume.png $SIM_OUT/class_image.png"
fi
echo
if [ "$status" -eq 0 ] && [ "$run" -eq 0 ] && [ "$code" -eq 2 ] && [ "$sim" -eq 0 ]; then
  echo "demo: OK (log: $LOG)"
else
  echo "demo: FAILED (log: $LOG)"
  exit 1
fi
