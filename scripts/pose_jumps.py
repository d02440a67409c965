"""Where a run's pose error came from: the max error and each step of the
estimate that moved more than 0.3 m beyond the true motion in one trace
sample (a pose-graph correction: a loop closure, right or wrong).
Usage: python3 scripts/pose_jumps.py runs/<run> ...
"""
import json,sys,math
for d in sys.argv[1:]:
    rows=[]
    for l in open(d+'/trace.jsonl'):
        try: j=json.loads(l)
        except: continue
        if j.get('event')=='pose' and j.get('true'):
            rows.append((j['t'],j['estimated'],j['true']))
        if j.get('event')=='map_room_done': tend=j['t']
    t0=rows[0][2]
    c,s=math.cos(t0['theta_rad']),math.sin(t0['theta_rad'])
    def tr(t):
        dx,dy=t['x_m']-t0['x_m'],t['y_m']-t0['y_m']
        return c*dx+s*dy,-s*dx+c*dy
    prev=None; mx=(0,0); big=[]
    for tt,e,t in rows:
        tx,ty=tr(t)
        err=math.hypot(e['x_m']-tx,e['y_m']-ty)
        if err>mx[0]: mx=(err,tt)
        if prev:
            b=(e['x_m']-prev[0]-(tx-prev[2]), e['y_m']-prev[1]-(ty-prev[3]))
            jump=math.hypot(*b)
            if jump>0.3: big.append((round(tt,1),round(jump,2),round(err,2)))
        prev=(e['x_m'],e['y_m'],tx,ty)
    print(d, 'max err %.2f at %.0f s'%mx, 'jumps>0.3m (t, size, err after):', big[:8])
