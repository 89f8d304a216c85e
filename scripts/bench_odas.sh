#!/usr/bin/env bash
# SPDX-License-Identifier: MIT
# Whole-run CPU of earshot against ODAS (github.com/introlab/odas, MIT) on the same input, in one session.
#
#   scripts/bench_odas.sh ODAS_SRC [--build DIR] [--runs N] [--seconds S] [--odas-rate 16000|48000] [--work DIR]
#                                   [--as-shipped]
#
# ODAS_SRC is a source tree of ODAS; this script fetches nothing. To get one: `git clone
# https://github.com/introlab/odas`, or, where only a mirror is reachable, `git clone MIRROR.git odas-src` (the
# project's lead fetches one with `fetch github:introlab/odas`). The tree is copied to the work directory and
# built there (CMake, Release, ODAS's own flags); no ODAS file enters this repository. Unless --as-shipped, the
# copy's odaslive has its per-module clock() profiling calls turned into constants (sed on demo/odaslive/threads.c),
# so that ODAS runs at its cheapest. ODAS needs libconfig, ALSA and PulseAudio headers (installed here with apt-get
# when missing, like scripts/setup.sh).
#
# Input: scenes/hopping_speech.scene stretched to S seconds (default 60), rendered by `earshot simulate` for
# configs/roman.conf (6 microphones, 48 kHz), written as 16-bit PCM: a WAV for earshot, the same samples raw and
# interleaved for ODAS. earshot runs `earshot run --config configs/roman.conf` (every default: noise reduction,
# tracker); ODAS runs `odaslive -s` (one thread) with a config written here for the same six microphones (array
# frame: centred on their centroid, as earshot), the full sphere (every microphone and the spatial filter pass
# every direction), its shipped SSL (scans at icosphere levels 2 and 4, 4 potential sources, interpolation 4) and
# SST (Kalman) writing potential and tracked sources as JSON to files, separation, post-filter and
# classification off (their sinks are blackholes, so ODAS does not run them). --odas-rate: ODAS's processing rate
# (16000, the default: resampled from 48 kHz as its shipped configs do, frames of 256 / hops of 128 samples;
# 48000: no resampling, frames of 1024 / hops of 512).
#
# Measured: user + system CPU seconds of each whole process (start-up included) and its peak RSS (os.wait4),
# alternating the two programs N times (default 5); printed: the medians per audio second and earshot / ODAS.
set -euo pipefail

root="$(cd "$(dirname "$0")/.." && pwd)"
odas_src=""
build="$root/build"
runs=5
seconds=60
rate=16000
work=""
shipped=0
while [ $# -gt 0 ]; do
  case "$1" in
    --build) build="$2"; shift 2 ;;
    --runs) runs="$2"; shift 2 ;;
    --seconds) seconds="$2"; shift 2 ;;
    --odas-rate) rate="$2"; shift 2 ;;
    --work) work="$2"; shift 2 ;;
    --as-shipped) shipped=1; shift ;;
    -h|--help) sed -n '3,30p' "$0"; exit 0 ;;
    -*) echo "bench_odas: unknown option $1" >&2; exit 2 ;;
    *) odas_src="$1"; shift ;;
  esac
done
if [ -z "$odas_src" ] || [ ! -f "$odas_src/CMakeLists.txt" ] || [ ! -d "$odas_src/demo/odaslive" ]; then
  echo "bench_odas: ODAS_SRC must be an ODAS source tree (with CMakeLists.txt and demo/odaslive); got '${odas_src}'." >&2
  echo "  get one with: git clone https://github.com/introlab/odas odas-src" >&2
  exit 2
fi
case "$rate" in 16000|48000) ;; *) echo "bench_odas: --odas-rate must be 16000 or 48000, got $rate" >&2; exit 2 ;; esac
[ -n "$work" ] || work="$(mktemp -d /tmp/earshot-bench-odas-XXXXXX)"
mkdir -p "$work"
earshot="$build/earshot"
[ -x "$earshot" ] || { echo "bench_odas: no $earshot; run make build first" >&2; exit 2; }

# ODAS's build dependencies.
missing=()
for p in libconfig-dev libasound2-dev libpulse-dev libfftw3-dev cmake pkg-config sox; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "bench_odas: installing ${missing[*]}" >&2
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO=sudo
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# Build ODAS from a copy.
rm -rf "$work/odas-src" "$work/odas-build"
cp -r "$odas_src" "$work/odas-src"
if [ "$shipped" -eq 0 ]; then
  sed -i 's/= clock();/= 0;/g' "$work/odas-src/demo/odaslive/threads.c"
fi
cmake -S "$work/odas-src" -B "$work/odas-build" -DCMAKE_BUILD_TYPE=Release >"$work/odas-cmake.log" 2>&1 ||
  { echo "bench_odas: ODAS cmake failed, see $work/odas-cmake.log" >&2; exit 1; }
nice cmake --build "$work/odas-build" -j2 >"$work/odas-build.log" 2>&1 ||
  { echo "bench_odas: ODAS build failed, see $work/odas-build.log" >&2; exit 1; }
odaslive="$work/odas-build/bin/odaslive"
[ -x "$odaslive" ] || { echo "bench_odas: no odaslive after the build ($odaslive)" >&2; exit 1; }

# The input, once.
config="$root/configs/roman.conf"
sed "s/duration: *[0-9.]*/duration: $seconds/" "$root/scenes/hopping_speech.scene" >"$work/long.scene"
"$earshot" simulate --config "$config" --scene "$work/long.scene" --output "$work/long.wav" \
  --truth "$work/truth.json" 2>/dev/null
sox "$work/long.wav" -b 16 -e signed-integer "$work/in16.wav"
sox "$work/in16.wav" -t raw "$work/in16.raw"

# ODAS's config: roman.conf's microphones in the array frame (centroid origin).
python3 - "$config" "$work" "$rate" <<'EOF'
import re, sys
conf, work, rate = sys.argv[1], sys.argv[2], int(sys.argv[3])
text = open(conf).read()
mics = []
for m in re.finditer(r"micro_\d+\{([^}]*)\}", text):
    body = m.group(1)
    mics.append([float(re.search(k + r":\s*([-0-9.eE+]+)", body).group(1)) for k in ("posx", "posy", "posz")])
centre = [sum(m[i] for m in mics) / len(mics) for i in range(3)]
frame, hop = (256, 128) if rate == 16000 else (1024, 512)
raw_hop = hop * 48000 // rate
mic_text = ",\n".join(
    "    { mu = ( %+.5f, %+.5f, %+.5f ); sigma2 = ( 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0 ); "
    "direction = ( 0.0, 0.0, 1.0 ); angle = ( 180.0, 180.0 ); }" % tuple(m[i] - centre[i] for i in range(3))
    for m in mics)
cfg = f"""version = "2.1";
raw: {{ fS = 48000; hopSize = {raw_hop}; nBits = 16; nChannels = {len(mics)};
        interface: {{ type = "file"; path = "{work}/in16.raw"; }} }};
mapping: {{ map: ( {", ".join(str(i + 1) for i in range(len(mics)))} ); }};
general: {{
  epsilon = 1E-20;
  size: {{ hopSize = {hop}; frameSize = {frame}; }};
  samplerate: {{ mu = {rate}; sigma2 = 0.01; }};
  speedofsound: {{ mu = 343.0; sigma2 = 25.0; }};
  mics = (
{mic_text}
  );
  spatialfilters = ( {{ direction = ( 0.0, 0.0, 1.0 ); angle = ( 180.0, 180.0 ); }} );
  nThetas = 181;
  gainMin = 0.25;
}};
sne: {{ b = 3; alphaS = 0.1; L = 150; delta = 3.0; alphaD = 0.1; }};
ssl: {{
  nPots = 4; nMatches = 10; probMin = 0.5; nRefinedLevels = 1; interpRate = 4;
  scans = ( {{ level = 2; delta = -1; }}, {{ level = 4; delta = -1; }} );
  potential: {{ format = "json"; interface: {{ type = "file"; path = "{work}/odas_pots.json"; }}; }};
}};
sst: {{
  mode = "kalman"; add = "dynamic";
  active = ( {{ weight = 1.0; mu = 0.3; sigma2 = 0.0025 }} );
  inactive = ( {{ weight = 1.0; mu = 0.15; sigma2 = 0.0025 }} );
  sigmaR2_prob = 0.0025; sigmaR2_active = 0.0225; sigmaR2_target = 0.0025;
  Pfalse = 0.1; Pnew = 0.1; Ptrack = 0.8;
  theta_new = 0.9; N_prob = 5; theta_prob = 0.8; N_inactive = ( 150, 200, 250, 250 ); theta_inactive = 0.9;
  kalman: {{ sigmaQ = 0.001; }};
  particle: {{ nParticles = 1000; st_alpha = 2.0; st_beta = 0.04; st_ratio = 0.5; ve_alpha = 0.05; ve_beta = 0.2;
              ve_ratio = 0.3; ac_alpha = 0.5; ac_beta = 0.2; ac_ratio = 0.2; Nmin = 0.7; }};
  target: ();
  tracked: {{ format = "json"; interface: {{ type = "file"; path = "{work}/odas_tracks.json"; }}; }};
}};
sss: {{
  mode_sep = "dds"; mode_pf = "ms"; gain_sep = 1.0; gain_pf = 10.0;
  dds: {{ }}; dgss: {{ mu = 0.01; lambda = 0.5; }}; dmvdr: {{ }};
  ms: {{ alphaPmin = 0.07; eta = 0.5; alphaZ = 0.8; thetaWin = 0.3; alphaWin = 0.3; maxAbsenceProb = 0.9; Gmin = 0.01;
        winSizeLocal = 3; winSizeGlobal = 23; winSizeFrame = 256; }};
  ss: {{ Gmin = 0.01; Gmid = 0.9; Gslope = 10.0; }};
  separated: {{ fS = 16000; hopSize = 128; nBits = 16; interface: {{ type = "blackhole"; }}; }};
  postfiltered: {{ fS = 16000; hopSize = 128; nBits = 16; interface: {{ type = "blackhole"; }}; }};
}};
classify: {{
  frameSize = 1024; winSize = 3; tauMin = 32; tauMax = 200; deltaTauMax = 7; alpha = 0.3; gamma = 0.05; phiMin = 0.15;
  r0 = 0.2;
  category: {{ format = "undefined"; interface: {{ type = "blackhole"; }}; }};
}};
"""
open(work + "/odas.cfg", "w").write(cfg)
EOF

# Alternate the two programs; medians.
python3 - "$earshot" "$odaslive" "$config" "$work" "$runs" "$seconds" "$rate" <<'EOF'
import os, statistics, subprocess, sys
earshot, odaslive, config, work, runs, seconds, rate = sys.argv[1:8]
runs, seconds = int(runs), float(seconds)

def measure(argv):
    with open(os.path.join(work, "stdout.log"), "w") as out:
        p = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, cwd=work)
        _, status, usage = os.wait4(p.pid, 0)
    if status != 0:
        sys.exit("bench_odas: %s failed (status %d), see %s/stdout.log" % (argv[0], status, work))
    return (usage.ru_utime + usage.ru_stime) / seconds, usage.ru_maxrss / 1024.0

programs = {
    "earshot": [earshot, "run", "--config", config, "--input", os.path.join(work, "in16.wav"), "--output",
                os.path.join(work, "earshot.jsonl"), "--no-progress"],
    "odas": [odaslive, "-s", "-c", os.path.join(work, "odas.cfg")],
}
res = {k: [] for k in programs}
for _ in range(runs):
    for k, argv in programs.items():
        res[k].append(measure(argv))
med = {k: statistics.median(r[0] for r in v) for k, v in res.items()}
for k, v in res.items():
    print("%-7s %.5f CPU-s per audio second (median of %d: %s), peak RSS %.1f MB" %
          (k, med[k], runs, " ".join("%.5f" % r[0] for r in v), max(r[1] for r in v)))
print("earshot / odas: %.3f   (ODAS at %s Hz, %g s of 6-channel 48 kHz audio)" % (med["earshot"] / med["odas"], rate, seconds))
EOF
