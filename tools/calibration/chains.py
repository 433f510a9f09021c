#!/usr/bin/env python3
# Errors of what the sensors can determine: the long bones and the sums of the sensorless chains.
import json, glob, statistics as st, sys
groups = {'spine root->torso sensor (lowerback+upperback)': ['lowerback', 'upperback'],
          'neck torso->head sensor (thorax+lowerneck+upperneck)': ['thorax', 'lowerneck', 'upperneck'],
          'hip width (lhipjoint+rhipjoint)': ['lhipjoint', 'rhipjoint']}
for b in ['lfemur', 'rfemur', 'lhumerus', 'rhumerus', 'lradius', 'rradius', 'lclavicle', 'rclavicle']: groups[b] = [b]
for d in sys.argv[1:]:
    print(f'{d}:')
    allmed, allmax = [], []
    for name, bones in groups.items():
        e, m = [], []
        for f in sorted(glob.glob(f'{d}/*_cal.json')):
            T = json.load(open(f.replace('_cal', '_truth'))); R = json.load(open(f))
            t = sum(T['bone_lengths_m'][b] for b in bones)
            e.append(abs(sum(R['bones'][b]['length_m'] for b in bones) / t - 1)); m.append(abs(sum(R['bones'][b]['model_mean_m'] for b in bones) / t - 1))
        print(f'| {name} | {100*st.median(e):.1f} % / {100*max(e):.1f} % | {100*st.median(m):.1f} % / {100*max(m):.1f} % |')
    # per session: median and worst over these quantities
    ses = []
    for f in sorted(glob.glob(f'{d}/*_cal.json')):
        T = json.load(open(f.replace('_cal', '_truth'))); R = json.load(open(f))
        v = [abs(sum(R['bones'][b]['length_m'] for b in bs) / sum(T['bone_lengths_m'][b] for b in bs) - 1) for bs in groups.values()]
        ses.append((st.median(v), max(v)))
    print(f'sessions: median of per-session median {100*st.median(s[0] for s in ses):.2f} %, median of per-session worst {100*st.median(s[1] for s in ses):.1f} %, meeting 2 %/5 %: {sum(a <= .02 and b <= .05 for a, b in ses)}/{len(ses)}')
