#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# Installs the Debian packages earshot needs, only those missing. A fast no-op when all are present.
# Usage: scripts/setup.sh [core|full]   (core: build + tests of the pipeline; full adds jackd, chromium, MQTT
# and ROS 1)
# Then `npm ci` in viewer/ (three.js for the viewer, playwright-core for its browser test), skipped when
# viewer/node_modules is newer than viewer/package-lock.json.
set -euo pipefail
level=${1:-full}
core=(build-essential cmake pkg-config libgtest-dev libgmock-dev libbenchmark-dev libfftw3-dev libsndfile1-dev
      libsamplerate0-dev nlohmann-json3-dev libcli11-dev espeak-ng sox flac clang-14 libclang-rt-14-dev)
full=(jackd2 libjack-jackd2-dev chromium libmosquitto-dev mosquitto mosquitto-clients
      libroscpp-dev libstd-msgs-dev libgeometry-msgs-dev libsensor-msgs-dev
      python3-rosmaster python3-rostopic python3-geometry-msgs python3-sensor-msgs pocketsphinx pocketsphinx-en-us)
pkgs=("${core[@]}")
[ "$level" = full ] && pkgs+=("${full[@]}")
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# Node 20 or later is expected (playwright-core); Debian's nodejs/npm only when there is no node at all.
command -v npm >/dev/null 2>&1 || missing+=(nodejs npm)
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}" >&2
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO=sudo
  echo 'jackd2 jackd/tweak_rt_limits boolean false' | $SUDO debconf-set-selections 2>/dev/null || true
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
viewer="$(cd "$(dirname "$0")/.." && pwd)/viewer"
stamp="$viewer/node_modules/.package-lock.json"
if [ ! -f "$stamp" ] || [ "$viewer/package-lock.json" -nt "$stamp" ] || [ "$viewer/package.json" -nt "$stamp" ]; then
  echo "setup: npm ci in $viewer" >&2
  (cd "$viewer" && npm ci --no-audit --no-fund --loglevel=error)
fi
# The measured responses of a real array (docs/realdata.md) are not in the repository: check that they are where
# the tests look (EARSHOT_REALDATA, else ../shared/realdata) and that they are the files the tests were made on.
root="$(cd "$(dirname "$0")/.." && pwd)"
realdata="${EARSHOT_REALDATA:-$root/../shared/realdata}"
if [ "$level" = full ]; then
  if [ ! -d "$realdata/polimi-ula32-office" ]; then
    echo "setup: measured responses not found at $realdata/polimi-ula32-office: the realdata test will fail;" \
         "set EARSHOT_REALDATA (docs/realdata.md)" >&2
  elif ! (cd "$realdata" && sha256sum --quiet -c "$root/tests/golden/realdata.sha256" >/dev/null 2>&1); then
    echo "setup: the files in $realdata/polimi-ula32-office differ from tests/golden/realdata.sha256" >&2
    exit 1
  fi
fi
