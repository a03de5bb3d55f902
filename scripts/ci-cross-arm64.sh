#!/usr/bin/env bash
# The aarch64 cross build of the product (preset `aarch64`: tests and
# benchmarks off), as CI runs it (.ci/run) and `make cross-arm64` does:
#   1. the arm64 sysroot, made or brought up to date by
#      scripts/make-arm64-sysroot.sh (seconds when nothing changed);
#   2. cmake --preset aarch64 [CMAKE ARGS...] && cmake --build --preset aarch64;
#   3. stage_planner, stage_pcap and stage_world must be ELF aarch64 binaries;
#   4. smoke check under qemu-aarch64 -L SYSROOT: stage_planner --version and
#      --check of every shipped profile in config/ (no sockets, no threads).
# STAGE_AARCH64_SYSROOT picks the sysroot (default /opt/sysroot-arm64, outside
# the clone so that a re-run reuses it), JOBS the build's parallelism.
# Usage: scripts/ci-cross-arm64.sh [CMAKE CONFIGURE ARGS...]
set -euo pipefail
cd "$(dirname "$0")/.."
export STAGE_AARCH64_SYSROOT=${STAGE_AARCH64_SYSROOT:-/opt/sysroot-arm64}
sysroot=$STAGE_AARCH64_SYSROOT
jobs=${JOBS:-$(nproc)}
bin=build/aarch64/bin
say() { echo "ci: cross-arm64: $*"; }
t0=$SECONDS

say "sysroot $sysroot (scripts/make-arm64-sysroot.sh, packages tagged lib/target in scripts/deps/packages.txt)"
scripts/make-arm64-sysroot.sh "$sysroot"
t1=$SECONDS
say "sysroot ready ($((t1 - t0)) s)"

say "configure: cmake --preset aarch64 $*"
log=build/aarch64/configure.log
mkdir -p build/aarch64
cmake --preset aarch64 "$@" >"$log" 2>&1 || { cat "$log"; say "FAILED: configure"; exit 1; }
# Parts of the tree that are not product and are left out in the cross build
# (the simulator's run report and stage_sim need OpenCV imgcodecs, which the sysroot
# does not carry): listed so that a skip is seen, not silent.
grep -E "^-- stage_.*(skipped|disabled)" "$log" | sed 's/^-- /ci: cross-arm64:   configure: /' || true

say "build: cmake --build --preset aarch64 -j $jobs"
cmake --build --preset aarch64 -j "$jobs" || { say "FAILED: build"; exit 1; }
t2=$SECONDS
say "built ($((t2 - t1)) s)"

for exe in stage_planner stage_pcap stage_world; do
  info=$(file -b "$bin/$exe" 2>&1) || true
  case $info in
    *"ELF 64-bit"*"ARM aarch64"*) say "$bin/$exe: ${info%%, BuildID*}" ;;
    *) say "FAILED: $bin/$exe is not an aarch64 executable: $info"; exit 1 ;;
  esac
done

if command -v qemu-aarch64 >/dev/null; then
  run() { qemu-aarch64 -L "$sysroot" "$@"; }
  version=$(run "$bin/stage_planner" --version) || { say "FAILED: qemu-aarch64 stage_planner --version"; exit 1; }
  say "qemu-aarch64: stage_planner --version: $version"
  n=0
  for profile in $(find config -name '*.yaml' | sort); do
    # stage_sim scenarios and route files are not robot profiles (as in scripts/demo.sh).
    ! grep -qE '^(scenario|waypoints):' "$profile" || continue
    run "$bin/stage_planner" --config "$profile" --check >/dev/null ||
      { say "FAILED: qemu-aarch64 stage_planner --config $profile --check"; exit 1; }
    n=$((n + 1))
  done
  say "qemu-aarch64: stage_planner --check accepts all $n profiles in config/"
else
  say "qemu-aarch64 not installed: smoke check skipped"
fi
say "ok ($((SECONDS - t0)) s)"
