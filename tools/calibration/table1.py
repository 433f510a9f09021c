#!/usr/bin/env python3
# Table 1 figures: leave-one-out over the CMU subjects with the posecast-db calibration commands.
# usage: python3 table1.py POSECAST_DB OUTDIR [--lengths-only] [SUBJECT...]
import glob, json, math, os, subprocess, statistics as st, sys, time
H = sys.argv[1]; out = sys.argv[2]; os.makedirs(out, exist_ok=True)
extra = [a for a in sys.argv[3:] if a.startswith('--')]
only = [a for a in sys.argv[3:] if not a.startswith('--')]
SUBJECTS = os.environ.get('POSECAST_SHARED_DATA', os.path.join(os.path.dirname(os.path.abspath(__file__)), '../../../shared/data')) + '/cmu/subjects'
asfs = sorted(glob.glob(f'{SUBJECTS}/*/*.asf'))
rows = []
def angle(a, b):
    c = sum(x * y for x, y in zip(a, b)) / math.sqrt(sum(x * x for x in a) * sum(y * y for y in b))
    return math.degrees(math.acos(max(-1, min(1, c))))
for test in asfs:
    subj = os.path.basename(test)[:-4]
    if only and subj not in only: continue
    others = [a for a in asfs if a != test]
    model = f'{out}/model_wo_{subj}.skm'
    if not os.path.exists(model):
        subprocess.run([H, 'skeleton-model', '--out', model] + others, check=True, capture_output=True)
    for seed in (1, 2):
        rec, truth, res = f'{out}/{subj}_{seed}.rec', f'{out}/{subj}_{seed}_truth.json', f'{out}/{subj}_{seed}_cal.json'
        if not os.path.exists(rec):
            subprocess.run([H, 'simulate-calibration', '--asf', test, '--seed', str(seed), '--out', rec, '--truth', truth] + os.environ.get('SIM_ARGS', '').split(), check=True, capture_output=True)
        p = subprocess.run([H, 'calibrate', '--model', model, '--recording', rec, '--json', res] + extra, capture_output=True, text=True)
        if p.returncode != 0:
            rows.append((subj, seed, None, p.stderr.strip())); continue
        T = json.load(open(truth)); R = json.load(open(res))
        cal, mean, calp, meanp, dcal, dmean = [], [], [], [], [], []
        for b, v in R['bones'].items():
            l = T['bone_lengths_m'][b]
            e, m = abs(v['length_m'] - l) / l, abs(v['model_mean_m'] - l) / l
            (cal if v['observed'] else calp).append(e); (mean if v['observed'] else meanp).append(m)
            if v['observed']:
                dcal.append(angle(v['direction'], T['bone_directions'][b])); dmean.append(angle(v['model_direction'], T['bone_directions'][b]))
        terr, rerr = [], []
        for s, v in R['sensors'].items():
            a, b = v['translation_m'], T['sensors'][s]['translation_m']
            terr.append(1000 * math.dist(a, b))
            q, r = v['rotation_wxyz'], T['sensors'][s]['rotation_wxyz']
            d = abs(sum(x * y for x, y in zip(q, r))); rerr.append(math.degrees(2 * math.acos(min(1, d))))
        rows.append((subj, seed, dict(cal_med=st.median(cal), cal_max=max(cal), mean_med=st.median(mean), mean_max=max(mean),
                     prior_med=st.median(calp), prior_max=max(calp), mprior_med=st.median(meanp),
                     d_med=st.median(dcal), d_max=max(dcal), dm_med=st.median(dmean), dm_max=max(dmean),
                     t_max=max(terr), t_med=st.median(terr), r_max=max(rerr), r_med=st.median(rerr), secs=R['seconds'], conv=R['converged']), None))
print('| subject | seed | observed bones: calibrated median / worst | mean skeleton median / worst | observed directions: calibrated median / worst (deg) | mean skeleton directions median / worst (deg) | prior-only bones calibrated median / worst (mean skel. median) | sensor translation median / worst (mm) | sensor rotation median / worst (deg) | session s |')
print('|---|---|---|---|---|---|---|---|---|---|')
allr = []
for subj, seed, r, err in rows:
    if r is None: print(f'| {subj} | {seed} | rejected: {err} |'); continue
    allr.append(r)
    print(f"| {subj} | {seed} | {100*r['cal_med']:.1f} % / {100*r['cal_max']:.1f} % | {100*r['mean_med']:.1f} % / {100*r['mean_max']:.1f} % | {r['d_med']:.1f} / {r['d_max']:.1f} | {r['dm_med']:.1f} / {r['dm_max']:.1f} | {100*r['prior_med']:.1f} % / {100*r['prior_max']:.1f} % ({100*r['mprior_med']:.1f} %) | {r['t_med']:.1f} / {r['t_max']:.1f} | {r['r_med']:.2f} / {r['r_max']:.2f} | {r['secs']:.3f} |")
agg = lambda k: st.median([r[k] for r in allr])
print(f"\nmedians over {len(allr)} sessions: observed calibrated {100*agg('cal_med'):.2f} % (worst-bone median {100*agg('cal_max'):.1f} %), mean skeleton {100*agg('mean_med'):.2f} % ({100*agg('mean_max'):.1f} %); "
      f"directions calibrated {agg('d_med'):.2f} deg (worst {agg('d_max'):.1f}), mean skeleton {agg('dm_med'):.2f} deg (worst {agg('dm_max'):.1f}); "
      f"translation {agg('t_med'):.1f} mm (worst {agg('t_max'):.1f}); rotation {agg('r_med'):.2f} deg (worst {agg('r_max'):.2f}); time {agg('secs'):.3f} s (max {max(r['secs'] for r in allr):.3f} s); converged {sum(r['conv'] for r in allr)}/{len(allr)}")
print(f"sessions meeting median <= 2 % and worst <= 5 %: {sum(r['cal_med'] <= 0.02 and r['cal_max'] <= 0.05 for r in allr)}/{len(allr)}")
