#!/usr/bin/env bash
# Installs the Debian 12 packages the project needs (only those missing) and builds into build/.
# Safe to run any number of times. Needs root (or sudo) only when a package is missing.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$here"

PACKAGES=(
  build-essential cmake pkg-config git
  libeigen3-dev libsundials-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev googletest libbenchmark-dev
  iceoryx libiceoryx-posh-dev libiceoryx-hoofs-dev
  libfastrtps-dev libfastcdr-dev fastdds-tools fastddsgen
  iproute2
  cyclonedds-dev cyclonedds-tools tcpdump openssl
  clang-format-14 valgrind
  clang-14 libclang-rt-14-dev
  libfreetype-dev fonts-dejavu-core zlib1g-dev
  libhdf5-dev hdf5-tools
  slurmctld slurmd slurm-client munge
  libcpp-httplib-dev libssl-dev chromium python3
)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

jobs="${AFM_JOBS:-$(nproc)}"
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release ${AFM_CMAKE_ARGS:-} >/dev/null
cmake --build build -j "$jobs"
echo "setup: built into $here/build (executables in build/bin)"
