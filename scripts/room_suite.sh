#!/bin/sh
# SPDX-License-Identifier: MIT
# The room suite (issue 6) with the filter/beamformer overridden: writes a copy of CONFIG with
# filter.noise_reduction and beamformer.weighting set, then runs `earshot eval --suite` (docs/eval.md "Scene
# suite"), which renders every scene for the array, runs it and prints one table. Without overrides, call the
# command directly: earshot eval --suite scenes/suite --config configs/roman.conf [--config ...] [--scene NAME ...]
# Usage: scripts/room_suite.sh BUILD_DIR CONFIG NOISE_REDUCTION(on|off) WEIGHTING(phat|phat_beta) [SCENE...]
set -eu
build=$1; conf=$2; nr=$3; wt=$4; shift 4
suite=$(dirname "$0")/../scenes/suite
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
name=$(basename "$conf" .conf)
sed -e "s/noise_reduction: *[a-z]*/noise_reduction: $nr/" -e "s/weighting: *[a-z_]*/weighting: $wt/" "$conf" > "$tmp/$name.conf"
grep -q noise_reduction "$tmp/$name.conf" || printf 'filter{\n  noise_reduction: %s\n}\n' "$nr" >> "$tmp/$name.conf"
grep -q "weighting:" "$tmp/$name.conf" || printf 'beamformer{\n  weighting: %s\n}\n' "$wt" >> "$tmp/$name.conf"
args=""  # scene files given as paths -> --scene NAME (all from one folder)
for s in "$@"; do
  suite=$(dirname "$s")
  args="$args --scene $(basename "$s" .scene)"
done
echo "# $name, noise_reduction $nr, weighting $wt"
# shellcheck disable=SC2086
"$build/earshot" eval --suite "$suite" --config "$tmp/$name.conf" $args
