#!/usr/bin/env python3
# Table 1, reconstruction: eval with the calibrated vs the uncalibrated body, signals from the truth.
import glob, json, os, subprocess, sys
H, DB, out = sys.argv[1], sys.argv[2], sys.argv[3]; os.makedirs(out, exist_ok=True)
D = os.environ.get('POSECAST_SHARED_DATA', os.path.join(os.path.dirname(os.path.abspath(__file__)), '../../../shared/data')) + '/cmu/subjects'
asfs = sorted(glob.glob(f'{D}/*/*.asf'))
bodies = [('truth skeleton + true offsets (oracle)', lambda S, s: ['--calibration', f'{out}/{S}_{s}_truth.json']),
          ('calibrated', lambda S, s: ['--calibration', f'{out}/{S}_{s}_cal.json']),
          ('mean skeleton + nominal offsets', lambda S, s: ['--mean-skeleton', f'{out}/wo_{S}.skm']),
          ('truth skeleton + nominal offsets', lambda S, s: [])]
rows = []
for S in sys.argv[4:]:
    asf = f'{D}/{S}/{S}.asf'
    subprocess.run([H, 'skeleton-model', '--out', f'{out}/wo_{S}.skm'] + [a for a in asfs if a != asf], check=True, capture_output=True)
    tests = sorted(glob.glob(f'{D}/{S}/*.amc*'))[:3]
    for seed in (1, 2):
        subprocess.run([H, 'simulate-calibration', '--asf', asf, '--seed', str(seed), '--out', f'{out}/{S}_{seed}.rec', '--truth', f'{out}/{S}_{seed}_truth.json'], check=True, capture_output=True)
        subprocess.run([H, 'calibrate', '--model', f'{out}/wo_{S}.skm', '--recording', f'{out}/{S}_{seed}.rec', '--json', f'{out}/{S}_{seed}_cal.json'], check=True, capture_output=True)
        row = [S, seed, len(tests)]
        for name, flags in bodies:
            j = f'{out}/{S}_{seed}_eval.json'
            subprocess.run([H, 'eval', '--db', DB, '--leave-one-out', '--methods', 'ours', '--max-frames', '300', '--quiet',
                            '--signal-body', f'{out}/{S}_{seed}_truth.json', '--json', j] + flags(S, seed) + tests, check=True, capture_output=True)
            o = json.load(open(j))['results'][0]
            row.append((o['mean_deg'], o['mpjpe_cm'], o['frames']))
        rows.append(row)
print('| subject | seed | tests (frames) | ' + ' | '.join(n + ' deg / cm' for n, _ in bodies) + ' |')
print('|---|---|---|' + '---|' * len(bodies))
for r in rows:
    print(f'| {r[0]} | {r[1]} | {r[2]} ({r[3][2]}) | ' + ' | '.join(f'{m:.2f} / {c:.2f}' for m, c, _ in r[3:]) + ' |')
for i, (n, _) in enumerate(bodies):
    print(f'mean over sessions, {n}: {sum(r[3+i][0] for r in rows)/len(rows):.2f} deg, {sum(r[3+i][1] for r in rows)/len(rows):.2f} cm')
