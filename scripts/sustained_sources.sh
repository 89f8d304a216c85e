#!/bin/bash
# Sustained sources and noise reduction (issue 14 item 1, docs/ACCURACY.md): renders each scene for each config,
# runs it with filter.noise_reduction on (the config as it is) and off, and prints the peak's share of frames
# within 10 deg, its p90 and the detection rate (truth-active frames flagged active) for both.
# Usage: scripts/sustained_sources.sh EARSHOT WORKDIR "CONFIGS..." SCENES...
set -euo pipefail
e=$1 work=$2 configs=$3
shift 3
mkdir -p "$work"
printf '%-28s %-18s %8s %8s %8s | %8s %8s %8s\n' scene array "on<=10" "on p90" "on det" "off<=10" "off p90" "off det"
for conf in $configs; do
  a=$(basename "$conf" .conf)
  off="$work/$a.off.conf"
  if grep -q 'noise_reduction:' "$conf"; then sed 's/noise_reduction: *[a-z]*/noise_reduction: off/' "$conf" >"$off"
  else { cat "$conf"; printf '\nfilter{\n  noise_reduction: off\n}\n'; } >"$off"; fi
  for sc in "$@"; do
    n=$(basename "$sc" .scene)
    "$e" simulate --config "$conf" --scene "$sc" --output "$work/$n.$a.wav" --truth "$work/$n.$a.truth.json" >/dev/null
    row=()
    for mode in on off; do
      c=$conf; [ $mode = off ] && c=$off
      "$e" run --config "$c" --input "$work/$n.$a.wav" --output "$work/$n.$a.$mode.jsonl" >/dev/null 2>&1
      "$e" eval --json --truth "$work/$n.$a.truth.json" --estimates "$work/$n.$a.$mode.jsonl" >"$work/$n.$a.$mode.eval.json"
      row+=("$(python3 -c "import json,sys; r=json.load(open(sys.argv[1])); p=r['peak']; print('%7.1f%% %8.1f %7.1f%%' % (100*p['within_10_deg'], p['p90_deg'], 100*r['detection_rate']))" "$work/$n.$a.$mode.eval.json")")
    done
    printf '%-28s %-18s %s | %s\n' "$n" "$a" "${row[0]}" "${row[1]}"
  done
done
