#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# Installs the Debian packages earshot needs, only those missing. A fast no-op when all are present.
# Usage: scripts/setup.sh [core|full]   (core: build + tests of the pipeline; full adds jackd and chromium)
set -euo pipefail
level=${1:-full}
core=(build-essential cmake pkg-config libgtest-dev libgmock-dev libbenchmark-dev libfftw3-dev libsndfile1-dev
      libsamplerate0-dev nlohmann-json3-dev libcli11-dev espeak-ng sox flac)
full=(jackd2 libjack-jackd2-dev)
pkgs=("${core[@]}")
[ "$level" = full ] && pkgs+=("${full[@]}")
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
echo "setup: installing ${missing[*]}" >&2
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO=sudo
echo 'jackd2 jackd/tweak_rt_limits boolean false' | $SUDO debconf-set-selections 2>/dev/null || true
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
