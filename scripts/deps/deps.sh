# Sourced by scripts/install-deps.sh and scripts/make-arm64-sysroot.sh: reads
# scripts/deps/packages.txt (NAME TAG per line, see its header) and installs
# host packages with apt. Bash; the caller sets `set -euo pipefail`.

deps_list_file=${STAGE_DEPS_FILE:-$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/packages.txt}

# deps_packages TAG...: the packages with one of these tags, in file order.
# A malformed line or an unknown tag is an error, so that a typo cannot drop
# a package unseen.
deps_packages() {
  awk -v want=" $* " -v file="$deps_list_file" '
    { sub(/#.*/, "") }
    NF == 0 { next }
    NF != 2 || index(" tool lib sim test target cross ", " " $2 " ") == 0 {
      printf "%s:%d: want NAME TAG (tool lib sim test target cross): %s\n", file, NR, $0 > "/dev/stderr"
      bad = 1; exit 1
    }
    index(want, " " $2 " ") { print $1 }
    END { exit bad }' "$deps_list_file"
}

# deps_missing PACKAGE...: those not installed on this host, one a line.
deps_missing() {
  local p
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || echo "$p"
  done
}

# deps_apt_install WHO PACKAGE...: apt-get install (as root or through sudo),
# after one `apt-get update`. WHO prefixes the messages.
deps_apt_install() {
  local who=$1; shift
  local sudo=""
  if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null || { echo "$who: need root or sudo to install: $*" >&2; return 1; }
    sudo="sudo"
  fi
  echo "$who: installing $*"
  $sudo env DEBIAN_FRONTEND=noninteractive apt-get update -qq
  $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "$@"
}
