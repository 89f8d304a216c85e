#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# Checks, from the #include lines, that every folder of the library depends only on folders below it in the
# order of docs/architecture.md "Folders" (lowest first): no include loops between folders, and a frame's path
# from input to output line goes downward through each folder once. Exit 1 with each offending include.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
order=(core config dsp filter capture beam detect reduce track speech pipeline separate io ros run fuse sim eval)
rank() {
  local i
  for i in "${!order[@]}"; do [ "${order[$i]}" = "$1" ] && { echo "$i"; return; }; done
  echo -1
}
bad=0
for dir in "$root"/include/earshot/* "$root"/src/*; do
  [ -d "$dir" ] || continue
  folder=$(basename "$dir")
  r=$(rank "$folder")
  if [ "$r" -lt 0 ]; then
    echo "check_layers: folder $folder is not in the layer order (scripts/check_layers.sh, docs/architecture.md)"
    bad=1
    continue
  fi
  while IFS= read -r hit; do
    file=${hit%%:*}
    rest=${hit#*:}
    line=${rest%%:*}
    target=$(sed -E 's|.*#include "earshot/([a-z_]+)/.*|\1|' <<<"$rest")
    [ "$target" = "$folder" ] && continue
    t=$(rank "$target")
    if [ "$t" -lt 0 ] || [ "$t" -ge "$r" ]; then
      echo "check_layers: ${file#"$root"/}:$line: $folder includes $target, which is not below it"
      bad=1
    fi
  done < <(grep -n -H -E '#include "earshot/[a-z_]+/' "$dir"/* 2>/dev/null || true)
done
[ "$bad" -eq 0 ] && echo "check_layers: every folder includes only folders below it (${order[*]})"
exit "$bad"
