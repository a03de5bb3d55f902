#!/usr/bin/env bash
# Builds an arm64 (aarch64) Debian 12 sysroot for the cross build
# (toolchains/aarch64-linux-gnu.cmake, preset `aarch64`) without touching the
# host's own packages. Why a sysroot: several -dev packages the project needs
# (libyaml-cpp-dev, liboctomap-dev) are not Multi-Arch co-installable, so
# `apt-get install libyaml-cpp-dev:arm64` would remove the host's amd64 copy.
#
# What goes in: the `lib` (libraries the product links) and `target` (libc6-dev,
# libstdc++-12-dev) packages of scripts/deps/packages.txt, the list
# scripts/install-deps.sh installs on the host; a library added there reaches
# the sysroot on the next run. It also installs the `cross` tools on the host
# (debootstrap, g++-aarch64-linux-gnu, qemu-user).
#
# Re-runnable: the sysroot records what it was made from in .stage-sysroot;
# when that matches, the script only checks the host tools and ends. When the
# package list (or this script's layout) changed, it builds a new sysroot
# beside the old one and swaps it in at the end, so a failed run leaves the
# old one usable.
#
# Usage: make-arm64-sysroot.sh [DIR]   (default $STAGE_AARCH64_SYSROOT or
# /opt/sysroot-arm64; needs root or sudo unless DIR is up to date)
set -euo pipefail
. "$(dirname "$0")/deps/deps.sh"
dir=${1:-${STAGE_AARCH64_SYSROOT:-/opt/sysroot-arm64}}
dir=$(realpath -m "$dir")
mirror=${DEBIAN_MIRROR:-http://deb.debian.org/debian}
suite=bookworm
layout=3   # bump when the way the sysroot is assembled changes: forces a rebuild
stamp=$dir/.stage-sysroot

pkgs=$(deps_packages target lib)
tools=$(deps_packages cross)
want=$(printf 'layout %s\nsuite %s arm64\n' "$layout" "$suite"; sort <<<"$pkgs")

up_to_date() { [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; }

mapfile -t tools <<<"$tools"
missing_tools=$(deps_missing "${tools[@]}")
if up_to_date && [ -z "$missing_tools" ]; then
  echo "make-arm64-sysroot: $dir is up to date ($(grep -vc -e '^layout' -e '^suite' "$stamp") packages)"
  exit 0
fi

if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "make-arm64-sysroot: need root or sudo" >&2; exit 1; }
  exec sudo env DEBIAN_MIRROR="$mirror" STAGE_DEPS_FILE="$deps_list_file" "$0" "$dir"
fi

if [ -n "$missing_tools" ]; then
  mapfile -t missing_tools <<<"$missing_tools"
  deps_apt_install make-arm64-sysroot "${missing_tools[@]}"
fi

# One run at a time per sysroot (CI and a developer may share /opt/sysroot-arm64).
mkdir -p "$(dirname "$dir")"
exec 9>"$dir.lock"
flock 9
if up_to_date; then
  echo "make-arm64-sysroot: $dir is up to date"
  exit 0
fi
# Replace only what this script made (or an empty folder), never another tree.
if [ -e "$dir" ] && [ -n "$(ls -A "$dir")" ] && [ ! -f "$stamp" ] && [ ! -d "$dir/debootstrap" ]; then
  echo "make-arm64-sysroot: $dir exists and was not made by this script; remove it or pick another DIR" >&2
  exit 1
fi
if [ -f "$stamp" ]; then
  echo "make-arm64-sysroot: package list changed, rebuilding $dir:"
  diff "$stamp" <(echo "$want") | sed -n 's/^< /  was: /p; s/^> /  now: /p' || true
fi

new=$dir.new
rm -rf "$new"
mkdir -p "$new"
echo "make-arm64-sysroot: debootstrap $suite arm64 from $mirror into $new"
# First stage only: download and unpack, no arm64 code is run (no qemu needed).
# --include resolves the packages' dependencies (Depends, not Recommends).
debootstrap --arch=arm64 --foreign --variant=minbase --include="$(paste -sd, <<<"$pkgs")" \
  "$suite" "$new" "$mirror"
# The first stage unpacks only the base system and leaves the rest, the
# --include packages among them, downloaded: unpack every package it fetched
# (debootstrap/debpaths: NAME PATH-IN-TARGET).
while read -r _ deb; do dpkg-deb -x "$new$deb" "$new"; done <"$new/debootstrap/debpaths"
# Absolute symlinks (libm.so -> /lib/...) would point into the host: make them relative.
find "$new" -type l -lname '/*' | while read -r link; do
  target=$(readlink "$link")
  ln -sfn "$(realpath -m --relative-to="$(dirname "$link")" "$new$target")" "$link"
done
# The alternatives a package's postinst would register (update-alternatives
# does not run in a first-stage debootstrap): the BLAS and LAPACK that
# libopencv-core links (libblas.so.3, liblapack.so.3 from their blas/ and
# lapack/ folders).
for lib in "$new"/usr/lib/*-linux-gnu/blas/lib*.so.3 "$new"/usr/lib/*-linux-gnu/lapack/lib*.so.3; do
  [ -e "$lib" ] || continue
  link=$(dirname "$(dirname "$lib")")/$(basename "$lib")
  [ -e "$link" ] || ln -s "$(basename "$(dirname "$lib")")/$(basename "$lib")" "$link"
done
# The downloaded .debs are not needed any more (about a third of the size).
rm -f "$new"/var/cache/apt/archives/*.deb
echo "$want" >"$new/.stage-sysroot"

rm -rf "$dir.old"
[ ! -e "$dir" ] || mv "$dir" "$dir.old"
mv "$new" "$dir"
rm -rf "$dir.old"
echo "make-arm64-sysroot: arm64 sysroot ready in $dir ($(du -sh "$dir" | cut -f1), $(wc -l <<<"$pkgs") packages from scripts/deps/packages.txt)"
