#!/usr/bin/env bash
# Installs every Debian 12 package that the build, the tests and the demo need.
# Non-interactive and idempotent: packages already installed are not touched,
# and `apt-get update` runs only when something is missing.
set -euo pipefail

PACKAGES=(
  # toolchain
  build-essential cmake ninja-build pkg-config git
  clang libclang-rt-14-dev            # fuzz preset (libFuzzer) and sanitizer runtimes
  # libraries
  libboost-dev                        # Boost.Lockfree
  libyaml-cpp-dev                     # config
  libeigen3-dev                       # fixed-size maths
  liboctomap-dev                      # world model
  zlib1g-dev                          # checkpoint CRC32
  libassimp-dev                       # simulator: mesh worlds (STL/OBJ/PLY)
  libpcap-dev                         # pcap read/write
  libopencv-dev                       # simulator run report: map_topdown.png, explored_volume.png (core, imgproc, imgcodecs)
  nlohmann-json3-dev                  # simulator run report: report.json
  libsystemd-dev                      # sd_notify (headers; the app speaks the protocol itself)
  python3-canmatrix can-utils         # DBC check in tests with a standard CAN tool; candump/cansend
  # tests and benchmarks
  googletest libgtest-dev libgmock-dev libbenchmark-dev
  systemd                             # systemd-analyze verify/security in tests
  python3                             # report scripts
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "install-deps: need root or sudo to install: ${missing[*]}" >&2; exit 1; }
  SUDO="sudo"
fi

echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "install-deps: done"
