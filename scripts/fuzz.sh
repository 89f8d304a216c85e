#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# Builds the libFuzzer targets of fuzz/ (clang-14, ASan + UBSan, -DEARSHOT_FUZZ=ON) in BUILD and runs each for
# SECONDS, from a seed corpus made of the project's own files (configs/, scenes/, fuzz/seeds/, small audio files
# made with sox) plus what earlier runs kept in BUILD/corpus/. Fails on the first finding (crash, leak, timeout,
# UBSan report), leaving the input in BUILD/findings/. Prints one line per target: executions, rate, corpus size.
# Usage: scripts/fuzz.sh [BUILD [SECONDS [TARGET...]]]     (docs/fuzzing.md)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build-fuzz}"
seconds="${2:-60}"
shift 2 2>/dev/null || shift $#
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(brace json http audio)
command -v clang++-14 >/dev/null || { echo "fuzz: clang++-14 is missing: run scripts/setup.sh" >&2; exit 1; }
if [ ! -f "$build/CMakeCache.txt" ]; then
  CC=clang-14 CXX=clang++-14 cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DEARSHOT_FUZZ=ON >/dev/null
fi
cmake --build "$build" -j"${JOBS:-2}" --target $(printf 'fuzz_%s ' "${targets[@]}") >/dev/null

seeds="$build/seeds"
mkdir -p "$seeds"/{brace,json,http,audio} "$build/findings"
cp "$root"/configs/*.conf "$seeds/brace/"
find "$root/scenes" -name '*.scene' -exec cp {} "$seeds/brace/" \;
cp "$root"/fuzz/seeds/json/* "$seeds/json/"
cp "$root"/fuzz/seeds/http/* "$seeds/http/"
if [ ! -f "$seeds/audio/float.wav" ]; then
  sox -n -r 48000 -c 2 -b 16 "$seeds/audio/pcm16.wav" synth 0.02 sine 440 2>/dev/null
  sox -n -r 48000 -c 2 -e floating-point -b 32 "$seeds/audio/float.wav" synth 0.02 sine 440 2>/dev/null
  sox -n -r 16000 -c 1 -b 24 "$seeds/audio/mono24.flac" synth 0.02 sine 440 2>/dev/null
  sox -n -r 44100 -c 2 -b 16 "$seeds/audio/stereo.aiff" synth 0.02 sine 440 2>/dev/null
fi

status=0
for t in "${targets[@]}"; do
  corpus="$build/corpus/$t"
  mkdir -p "$corpus"
  log="$build/fuzz_$t.log"
  max_len=65536
  [ "$t" = http ] && max_len=12000
  [ "$t" = audio ] && max_len=32768
  # -timeout: one input taking over 10 s is a finding; -rss_limit_mb: so is a reader that takes over 2 GB.
  if ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
      "$build/fuzz/fuzz_$t" -max_total_time="$seconds" -max_len="$max_len" -timeout=10 -rss_limit_mb=2048 \
      -dict="$root/fuzz/$t.dict" -artifact_prefix="$build/findings/$t-" -print_final_stats=1 \
      "$corpus" "$seeds/$t" >"$log" 2>&1; then
    runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo '?')
    rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$' || echo '?')
    size=$(find "$corpus" -type f | wc -l)
    echo "fuzz_$t: ${seconds} s clean, $runs executions ($rate/s), corpus $size inputs"
  else
    echo "fuzz_$t: FINDING (see $log; input in $build/findings/)" >&2
    grep -E 'ERROR|SUMMARY|runtime error|Test unit written' "$log" | head -20 >&2
    status=1
  fi
done
exit $status
