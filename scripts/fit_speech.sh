#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# Fits the speech classifier (docs/speech.md) and rewrites src/speech/speech_weights.hpp:
#   scripts/fit_speech.sh [BUILD_DIR] [PER_CLASS=8] [HIDDEN=8]   (the checked-in weights: the defaults)
# Needs espeak-ng (scripts/setup.sh full). Renders the `fit` set of tests/tools/speech_data.hpp (never the
# evaluation scenes of tests/unit/test_speech.cpp) with the project's simulator.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build}"
per_class="${2:-8}"
hidden="${3:-8}"
command -v espeak-ng >/dev/null || { echo "fit_speech.sh: espeak-ng is missing (scripts/setup.sh full)" >&2; exit 2; }
cmake --build "$build" --target fit_speech -j2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$build/tests/fit_speech" "$root/configs/roman.conf" "$tmp/speech_weights.hpp" "$per_class" "$hidden" "$tmp"
cp "$tmp/speech_weights.hpp" "$root/src/speech/speech_weights.hpp"
clang-format -i "$root/src/speech/speech_weights.hpp" 2>/dev/null || true  # the repository's .clang-format
echo "fit_speech.sh: wrote src/speech/speech_weights.hpp"
