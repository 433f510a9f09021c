#!/usr/bin/env python3
# Per-bone median / worst relative error and median absolute error over the sessions of a table1.py output folder.
import json, glob, statistics as st, collections, sys
for d in sys.argv[1:]:
    rel, ab, mean = collections.defaultdict(list), collections.defaultdict(list), collections.defaultdict(list)
    for f in sorted(glob.glob(f'{d}/*_cal.json')):
        T = json.load(open(f.replace('_cal', '_truth'))); R = json.load(open(f))
        for b, v in R['bones'].items():
            if not v['observed']: continue
            l = T['bone_lengths_m'][b]
            rel[b].append(abs(v['length_m'] / l - 1)); ab[b].append(1000 * abs(v['length_m'] - l)); mean[b].append(abs(v['model_mean_m'] / l - 1))
    print(f'{d}:')
    print('| bone | true length median (m) | calibrated median / worst | abs. median (mm) | mean skeleton median / worst |')
    print('|---|---|---|---|---|')
    for b in rel:
        ls = [json.load(open(f.replace('_cal', '_truth')))['bone_lengths_m'][b] for f in sorted(glob.glob(f'{d}/*_cal.json'))]
        print(f'| {b} | {st.median(ls):.3f} | {100*st.median(rel[b]):.1f} % / {100*max(rel[b]):.1f} % | {st.median(ab[b]):.1f} | {100*st.median(mean[b]):.1f} % / {100*max(mean[b]):.1f} % |')
