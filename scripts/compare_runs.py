#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
# Whole-run cost of two earshot builds on the same input, measured in one session, alternating runs so that the
# shared machine's load hits both: CPU seconds (user + system of the whole process, start-up included) per audio
# second, and peak RSS. Prints each build's median and the ratio new / old.
#   scripts/compare_runs.py OLD_EARSHOT NEW_EARSHOT [--runs 5] [--seconds 60] [--work DIR]
# The input is made by the new build's simulator: scenes/hopping_speech.scene stretched to --seconds.
import argparse, os, re, statistics, subprocess, sys, tempfile

root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ap = argparse.ArgumentParser()
ap.add_argument("old")
ap.add_argument("new")
ap.add_argument("--runs", type=int, default=5)
ap.add_argument("--seconds", type=float, default=60)
ap.add_argument("--work", default=tempfile.mkdtemp(prefix="earshot-compare-"))
a = ap.parse_args()
os.makedirs(a.work, exist_ok=True)
config = os.path.join(root, "configs", "roman.conf")
scene_text = open(os.path.join(root, "scenes", "hopping_speech.scene")).read()
scene_text = re.sub(r"duration: *[0-9.]+", "duration: %g" % a.seconds, scene_text)
scene = os.path.join(a.work, "long.scene")
open(scene, "w").write(scene_text)
audio = os.path.join(a.work, "long.flac")
subprocess.run([a.new, "simulate", "--config", config, "--scene", scene, "--output", audio,
                "--truth", os.path.join(a.work, "truth.json")], check=True, stderr=subprocess.DEVNULL)

def one_run(binary):
    p = subprocess.Popen([binary, "run", "--config", config, "--input", audio, "--output",
                          os.path.join(a.work, "out.jsonl"), "--no-progress"])
    _, status, usage = os.wait4(p.pid, 0)  # this child's own usage and peak RSS
    if status != 0:
        sys.exit("%s run failed (status %d)" % (binary, status))
    return (usage.ru_utime + usage.ru_stime) / a.seconds, usage.ru_maxrss / 1024.0

results = {"old": [], "new": []}
for _ in range(a.runs):
    for name in ("old", "new"):
        results[name].append(one_run(getattr(a, name)))
for name in ("old", "new"):
    cpu = statistics.median(r[0] for r in results[name])
    print("%s: %.5f CPU-s per audio-s (median of %d), peak RSS %.1f MB (largest run)"
          % (name, cpu, a.runs, max(r[1] for r in results[name])))
ratio = statistics.median(r[0] for r in results["new"]) / statistics.median(r[0] for r in results["old"])
print("new / old: %.3f" % ratio)
