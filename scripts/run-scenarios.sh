#!/usr/bin/env bash
# run-scenarios.sh [BUILD_DIR] [OUT_DIR] [MODES] [MISSIONS]: runs every
# shipped stage_sim scenario (config/sim/*.yaml with a top-level `scenario:`)
# whose mission is in MISSIONS (default "route explore": a scenario with a
# `route:` flies or walks it, one without explores on its own; every world
# has an explore scenario, *_explore.yaml) in each mode (default "lockstep
# hil"), one report directory per run (OUT_DIR/<scenario>_<mode>/), then
# prints one summary line per run and writes OUT_DIR/summary.md. A long
# evaluation (the hil runs are real time: tunnel_network_large_explore alone
# may take its hour): not part of ctest.
#   scripts/run-scenarios.sh build/release out lockstep explore
set -uo pipefail
BUILD_DIR=${1:-build/release}
OUT=${2:-$BUILD_DIR/scenarios}
MODES=${3:-lockstep hil}
MISSIONS=${4:-route explore}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
SIM="$BUILD_DIR/bin/stage_sim"
if [ ! -x "$SIM" ]; then
  echo "run-scenarios: $SIM not found: build first (make build)" >&2
  exit 1
fi
mkdir -p "$OUT"
failed=0
for f in "$ROOT"/config/sim/*.yaml; do
  grep -q '^scenario:' "$f" || continue
  name=$(basename "$f" .yaml)
  mission=explore
  grep -q '^route:' "$f" && mission=route
  case " $MISSIONS " in *" $mission "*) ;; *) continue ;; esac
  for mode in $MODES; do
    dir="$OUT/${name}_${mode}"
    rm -rf "$dir"
    echo "== $name ($mode, $mission) =="
    start=$(date +%s)
    extra=()
    [ "$mode" = hil ] && extra=(--pcap "$dir/$name.pcap")
    "$SIM" --scenario "$f" --mode "$mode" --report "$dir" "${extra[@]}" > "$dir.log" 2>&1
    code=$?
    echo "exit $code, $(( $(date +%s) - start )) s wall; $(tail -1 "$dir.log")"
    [ "$code" -eq 0 ] || failed=1
  done
done
python3 - "$OUT" <<'PY'
import json, os, sys
out = sys.argv[1]
rows = []
for d in sorted(os.listdir(out)):
    p = os.path.join(out, d, "report.json")
    if not os.path.isfile(p):
        continue
    r = json.load(open(p))
    ev = "; ".join(
        f"{e['name']} at {e['t_s']:.1f} s, seen after "
        + (f"{e['reaction_s']:.1f} s" if isinstance(e.get('reaction_s'), (int, float)) else "-")
        for e in r["events"]) or "-"
    lat = r["planner_latency_ms"]
    rows.append(f"| {r['scenario']} | {r['mode']} | {r.get('outcome', r['mission_state'])} | {r['sim_time_s']:.0f} | "
                f"{r['distance_m']:.0f} | {r['explored_volume_m3']:.0f} | {r['reachable_volume_m3']:.0f} | "
                f"{100 * r['coverage']:.1f} | {len(r['collisions'])} | "
                f"{lat['p50']:.1f} / {lat['p99']:.1f} / {lat['max']:.1f} | {r['planner_cpu_s']:.1f} | {ev} |")
head = ("| scenario | mode | mission | sim s | distance m | explored m3 | reachable m3 | coverage % | "
        "collisions | planner ms p50 / p99 / max | planner CPU s | scene changes |\n"
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
text = head + "\n" + "\n".join(rows) + "\n"
open(os.path.join(out, "summary.md"), "w").write(text)
print(text)
PY
exit $failed
