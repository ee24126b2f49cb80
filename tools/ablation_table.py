#!/usr/bin/env python3
"""docs/results.md's ablation table from a report's results.csv: per row (llpm, each llpm variant,
every method with and without +meaning) and env, the mean normalized score over its runs (a
rejected fit counts 0) and the lowest in brackets.

    python3 tools/ablation_table.py experiments/records/paper/report/results.csv
"""
import csv,collections,sys
rows=list(csv.DictReader(open(sys.argv[1])))
envs=['car','acrobot','quadrotor','hopper-standing','walker-standing']
order=['','per-second-rate','scalar-v','with-failures','no-prior','one-step','squared-rate','all-lengths','no-settle','small-clip','meaning']
d=collections.defaultdict(list)
for r in rows:
    if r['method']!='llpm' and r['variant'] not in ('','meaning'): continue
    if r['status']=='finished': s=float(r['normalized_score'])
    elif r['status']=='fit-rejected': s=None
    else: continue
    d[(r['method'],r['variant'],r['env'])].append(s)
def cell(v):
    if not v: return '–'
    sc=[0.0 if x is None else x for x in v]
    m=sum(sc)/len(sc)
    low=min(sc)
    rej=sum(x is None for x in v)
    notes=[]
    if len(v)<20: notes.append(f'{len(v)} of 20 runs')
    if rej: notes.append(f'{rej} fit rejected')
    n=f" ({'; '.join(notes)})" if notes else ''
    return f"{m:.2f} [{low:.2f}]{n}"
print('| row | '+' | '.join(envs)+' |')
print('|---|'+'---|'*len(envs))
for v in order:
    lab='llpm'+('+'+v if v else '')
    print(f'| {lab} | '+' | '.join(cell(d[('llpm',v,e)]) for e in envs)+' |')
for m in ['llpm-paper','gaifo','quadratic','lyap-risk']:
    for v in ['','meaning']:
        lab=m+('+'+v if v else '')
        print(f'| {lab} | '+' | '.join(cell(d[(m,v,e)]) for e in envs)+' |')
