#!/usr/bin/env bash
# Installs every Debian 12 package that the build, the tests and the demo need:
# the tool, lib, sim and test packages of scripts/deps/packages.txt (the list
# that scripts/make-arm64-sysroot.sh reads for the arm64 sysroot too).
# Non-interactive and idempotent: packages already installed are not touched,
# and `apt-get update` runs only when something is missing.
set -euo pipefail
. "$(dirname "$0")/deps/deps.sh"

packages=$(deps_packages tool lib sim test)
mapfile -t PACKAGES <<<"$packages"
missing=$(deps_missing "${PACKAGES[@]}")

if [ -z "$missing" ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

mapfile -t missing <<<"$missing"
deps_apt_install install-deps "${missing[@]}"
echo "install-deps: done"
