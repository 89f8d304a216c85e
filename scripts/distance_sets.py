#!/usr/bin/env python3
# SPDX-License-Identifier: MIT
# The distance scene sets of docs/ACCURACY.md "The cubic read and the interval's level" (issue 14 item 4): one
# speech talker per scene, free field and rooms, several arrays; each scene simulated once, then run and scored
# (`earshot eval --json`) with each build.
#   scripts/distance_sets.py run EARSHOT TAG SET WORK [SIMULATOR]   SET: ff | room | held; writes WORK/res/TAG-SET.json
#   scripts/distance_sets.py compare WORK SET TAG1 TAG2 ...          per scene and per array: medians, coverage
# SIMULATOR (default EARSHOT) renders the scenes, so that several builds are scored on the same files.
import json, os, subprocess, sys, statistics as st
from concurrent.futures import ThreadPoolExecutor
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
WORK = ''
SIM = ''
def talker(az, el, d, seed, snr, room=''):
    return (f"scene{{ duration: 6 seed: {seed} snr_db: {snr}\n{room}"
            f"  source_1{{ signal: speech level_db: -20 start_s: 0.3 position_1{{ azimuth: {az} elevation: {el} distance: {d} }} }}\n}}\n")
def room(sx, sy, sz, rt, ax, ay, az, yaw=0):
    return f"  room{{ size_x: {sx} size_y: {sy} size_z: {sz} rt60: {rt} array_x: {ax} array_y: {ay} array_z: {az} array_yaw_deg: {yaw} }}\n"
def sets(name):
    out = []
    if name == 'ff':  # tuning: free field, 5 resolving arrays
        for arr in ['configs/roman.conf','configs/circle6.conf','configs/cube8.conf','configs/arrays/minidsp_uma16.conf','configs/tetra4.conf']:
            s = 500
            for d in [0.5, 0.75, 1.0]:
                for az in [30, -120]:
                    s += 1; out.append((arr, f"ff_{d}_{az}", talker(az, 10, d, s, 30)))
    if name == 'room':  # tuning: 24 room scenes, roman
        s = 700
        for rt in [0.3, 0.5]:
            for d in [1, 2, 3]:
                for az in [60, -150, 0, 100]:
                    s += 1; out.append(('configs/roman.conf', f"room_{rt}_{d}_{az}", talker(az, 5, d, s, 25, room(7,6,3,rt,3.5,3,1.2))))
    if name == 'held':  # held apart: other room, seeds, directions, arrays
        s = 900
        for arr in ['configs/roman.conf','configs/cube8.conf','configs/circle6.conf']:
            for rt in [0.25, 0.45]:
                for d in [1.2, 1.8, 2.6]:
                    s += 1; out.append((arr, f"hroom_{rt}_{d}_x", talker(120 if d<2 else -60, 20, d, s, 25, room(5,4.2,2.7,rt,2.2,1.9,1.0,30))))
        for arr in ['configs/roman.conf','configs/arrays/minidsp_uma8.conf','configs/arrays/matrix_creator.conf','configs/tetra4.conf','configs/cube8.conf']:
            for d in [0.6, 0.9]:
                for az in [-10, 170]:
                    s += 1; out.append((arr, f"hff_{d}_{az}", talker(az, -10, d, s, 20)))
    return out
def one(binary, tag, arr, key, text):
    a = os.path.basename(arr).replace('.conf','')
    d = f"{WORK}/sc/{a}-{key}"; os.makedirs(d, exist_ok=True)
    sp = f"{d}/scene.scene"
    if not os.path.exists(f"{d}/in.wav") or open(sp).read() != text:
        open(sp,'w').write(text)
        subprocess.run([SIM or binary,'simulate','--config',f"{ROOT}/{arr}",'--scene',sp,'--output',f"{d}/in.wav",'--truth',f"{d}/truth.json"],check=True,capture_output=True)
    o = f"{d}/{tag}.jsonl"
    subprocess.run([binary,'run','--config',f"{ROOT}/{arr}",'--input',f"{d}/in.wav",'--output',o],check=True,capture_output=True)
    r = json.loads(subprocess.run([binary,'eval','--json','--truth',f"{d}/truth.json",'--estimates',o,'--config',f"{ROOT}/{arr}"],check=True,capture_output=True,text=True).stdout)
    e = r['estimate']; t = r['tracks']['sources'][0] if r['tracks']['sources'] else {}
    dist = float(key.split('_')[-2])
    return dict(arr=a, key=key, d=dist, det=r['detection_rate'], e_err=e['median_distance_error_m'], e_sig=e['distance_sigma']['median_sigma_m'],
                e_w1=e['distance_sigma']['within_1_sigma'], e_w2=e['distance_sigma']['within_2_sigma'], e_n=e['distance_sigma']['count'],
                e_deg=e['median_deg'], e_p90=e['p90_deg'], r_err=r['refined']['median_distance_error_m'], r_deg=r['refined']['median_deg'],
                r_w1=r['refined']['distance_sigma']['within_1_sigma'], r_w2=r['refined']['distance_sigma']['within_2_sigma'],
                t_err=t.get('median_distance_error_m'), t_w1=(t.get('distance_sigma') or {}).get('within_1_sigma'), t_det=t.get('detection_rate'))
def compare(name, tags):
    R = {t: json.load(open(f"{WORK}/res/{t}-{name}.json")) for t in tags}
    def med(v): v=[x for x in v if x is not None]; return st.median(v) if v else float('nan')
    def pooled(rows, k):
        n=sum(r['e_n'] for r in rows); return sum(r['e_n']*(r[k] or 0) for r in rows)/n if n else float('nan')
    print(f"{'scene':28s}" + ''.join(f"| {t:>34s} " for t in tags))
    for i, r0 in enumerate(R[tags[0]]):
        line = f"{r0['arr'][:10]+' '+r0['key']:28s}"
        for t in tags:
            r = R[t][i]
            te = r['t_err'] if r['t_err'] is not None else float('nan')
            line += f"| e {r['e_err']:.3f} s {r['e_sig'] or 0:.3f} w{r['e_w1']:.2f} t {te:.3f} r {r['r_err']:.3f} d{r['e_deg']:.2f} "
        print(line)
    groups = {}
    for i, r0 in enumerate(R[tags[0]]):
        g = r0['arr'] + (' ff' if 'ff' in r0['key'] else ' room')
        groups.setdefault(g, []).append(i)
    for g, idx in groups.items():
        line = f"{g:28s}"
        for t in tags:
            rows = [R[t][i] for i in idx]
            rel = 'ff' in g
            f = (lambda r, k: r[k]/r['d'] if r[k] is not None else None) if rel else (lambda r, k: r[k])
            line += f"| med e {med([f(r,'e_err') for r in rows]):.3f} t {med([f(r,'t_err') for r in rows]):.3f} r {med([f(r,'r_err') for r in rows]):.3f} w1 {pooled(rows,'e_w1'):.2f} w2 {pooled(rows,'e_w2'):.2f} deg {med([r['e_deg'] for r in rows]):.2f} "
        print(line)

if __name__ == '__main__':
    if len(sys.argv) >= 6 and sys.argv[1] == 'run':
        binary, tag, name, WORK = sys.argv[2:6]
        SIM = sys.argv[6] if len(sys.argv) > 6 else ''
        with ThreadPoolExecutor(2) as ex:
            res = list(ex.map(lambda x: one(binary, tag, *x), sets(name)))
        os.makedirs(f"{WORK}/res", exist_ok=True)
        json.dump(res, open(f"{WORK}/res/{tag}-{name}.json", 'w'), indent=0)
    elif len(sys.argv) >= 5 and sys.argv[1] == 'compare':
        WORK, name = sys.argv[2:4]
        compare(name, sys.argv[4:])
    else:
        sys.exit(__doc__ or 'usage: distance_sets.py run EARSHOT TAG SET WORK [SIMULATOR] | compare WORK SET TAG...')
