#!/bin/sh
# SPDX-License-Identifier: MIT
# The room suite (issue 6, docs/ACCURACY.md "Rooms"): renders every scene of scenes/suite/ for an array, runs it
# with the given filter/beamformer overrides and prints one line per scene: estimate median/p90/<=10 deg,
# detection rate, and the fraction of active frames.
# Usage: scripts/room_suite.sh BUILD_DIR CONFIG NOISE_REDUCTION(on|off) WEIGHTING(phat|phat_beta) [SCENE...]
set -u
build=$1; conf=$2; nr=$3; wt=$4; shift 4
scenes=${*:-$(ls "$(dirname "$0")"/../scenes/suite/*.scene)}
tmp=$(mktemp -d)
sed -e "s/noise_reduction: *[a-z]*/noise_reduction: $nr/" -e "s/weighting: *[a-z_]*/weighting: $wt/" "$conf" > "$tmp/c.conf"
grep -q noise_reduction "$tmp/c.conf" || printf 'filter{\n  noise_reduction: %s\n}\n' "$nr" >> "$tmp/c.conf"
grep -q "weighting:" "$tmp/c.conf" || printf 'beamformer{\n  weighting: %s\n}\n' "$wt" >> "$tmp/c.conf"
for s in $scenes; do
  n=$(basename "$s" .scene)
  "$build/earshot" simulate --config "$tmp/c.conf" --scene "$s" --output "$tmp/a.wav" --truth "$tmp/t.json" 2>/dev/null
  "$build/earshot" run --config "$tmp/c.conf" --input "$tmp/a.wav" --output "$tmp/o.jsonl"
  act=$(python3 -c "import json;f=[json.loads(l) for l in open('$tmp/o.jsonl')];f=[x for x in f if x.get('type')=='frame'];print('%.1f'%(100*sum(x['active'] for x in f)/len(f)))")
  if "$build/earshot" eval --json --truth "$tmp/t.json" --estimates "$tmp/o.jsonl" --config "$tmp/c.conf" > "$tmp/e.json" 2>/dev/null; then
    python3 -c "import json;r=json.load(open('$tmp/e.json'));e=r['estimate'];f=lambda v: float('nan') if v is None else v;print('%-28s %-12s nr=%-3s %-9s est median %6.2f p90 %6.2f <=10 %5.1f%%  detection %5.1f%%  active %s%%'%('$n','$(basename $conf .conf)','$nr','$wt',f(e['median_deg']),f(e['p90_deg']),100*f(e['within_10_deg']),100*f(r['detection_rate']),'$act'))" || true
  else
    printf '%-28s %-12s nr=%-3s %-9s (no talker)  active %s%%\n' "$n" "$(basename "$conf" .conf)" "$nr" "$wt" "$act"
  fi
done
rm -rf "$tmp"
