#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# Digests of what `earshot run` writes for the demo scene and the project's scenes, with the fields that
# measure time (CPU, wall clock, stage timings, publishing costs) removed: the check that a change to the
# code's structure left every output line as it was.
#   scripts/output_digest.sh EARSHOT WORKDIR            prints "name sha256" lines
#   scripts/output_digest.sh EARSHOT WORKDIR --check F  compares with the recorded file F (exit 1 on a change)
set -euo pipefail
earshot=$1
work=$2
root="$(cd "$(dirname "$0")/.." && pwd)"
mkdir -p "$work"
strip() {  # the timing fields out of the stats lines; every other byte as written
  sed -E -e 's/,"(cpu_seconds|wall_seconds|cpu_per_audio_second|realtime_factor)":[-0-9.e+]+//g' \
         -e 's/,"stage_ms_per_frame":\{[^}]*\}//' "$1"
}
digest() {  # name config input [run options...]
  local name=$1 config=$2 input=$3
  shift 3
  "$earshot" run --config "$config" --input "$input" --output "$work/$name.jsonl" --no-progress "$@"
  echo "$name $(strip "$work/$name.jsonl" | sha256sum | cut -d' ' -f1)"
}
{
  "$earshot" demo --output-dir "$work/demo" --no-view --no-serve >/dev/null
  digest demo "$root/configs/roman.conf" "$work/demo/demo.wav" --sector-maps
  for scene in "$root"/scenes/*.scene "$root"/scenes/suite/rt05_two_talkers.scene \
               "$root"/scenes/suite/rt05_fan6_talker.scene; do
    name=$(basename "$scene" .scene)
    "$earshot" simulate --config "$root/configs/roman.conf" --scene "$scene" --output "$work/$name.wav" \
      --truth "$work/$name.truth.json" 2>/dev/null
    digest "$name" "$root/configs/roman.conf" "$work/$name.wav"
  done
  # Other arrays and the paper-only config (defaults for everything else), the time-domain form.
  for config in cube8 tetra4 paper_only; do
    "$earshot" simulate --config "$root/configs/$config.conf" --scene "$root/scenes/hopping_speech.scene" \
      --output "$work/hop_$config.wav" --truth "$work/hop_$config.truth.json" 2>/dev/null
    digest "hopping_speech_$config" "$root/configs/$config.conf" "$work/hop_$config.wav" --sector-maps
  done
  { cat "$root/configs/paper_only.conf"; echo 'beamformer{ domain: time }'; } > "$work/time_domain.conf"
  "$earshot" simulate --config "$work/time_domain.conf" --scene "$root/scenes/static_white.scene" \
    --output "$work/time_domain.wav" --truth "$work/time_domain.truth.json" 2>/dev/null
  digest static_white_time_domain "$work/time_domain.conf" "$work/time_domain.wav"
} > "$work/digests.txt"
if [ "${3:-}" = --check ]; then
  if diff -u "$4" "$work/digests.txt"; then
    echo "output digests: $(wc -l < "$4") runs unchanged"
  else
    echo "output digests changed (recorded: $4; outputs in $work)" >&2
    exit 1
  fi
else
  cat "$work/digests.txt"
fi
