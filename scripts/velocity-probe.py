#!/usr/bin/env python3
"""velocity-probe.py DATASET [frames...]: how well the actor's input predicts the base
velocities it does not observe. Fits a small MLP (numpy, Adam) from k stacked policy
observations (command and previous action left out: they say what was asked, not what
happens) to the privileged base vx, vy, yaw rate; prints the held-out R² per target (episodes
split 80/20). Needs numpy and pyarrow (`pip install numpy pyarrow`); the dataset comes from
`drdp collect` (its `observation.privileged` holds the velocities)."""
import sys, glob
import numpy as np, pyarrow.parquet as pq

ds = sys.argv[1]
ks = [int(k) for k in sys.argv[2:]] or [1, 5]
t = pq.read_table(glob.glob(f'{ds}/data/chunk-*/*.parquet'))
obs = np.stack(t['observation.state'].to_numpy(zero_copy_only=False)).astype(np.float32)
priv = np.stack(t['observation.privileged'].to_numpy(zero_copy_only=False)).astype(np.float32)
ep = t['episode_index'].to_numpy()
keep = np.r_[0:3, 3:22, 22:41]  # gravity, q - q0, qdot
obs = obs[:, keep]
y = priv[:, [0, 1, 5]]  # base frame vx, vy, yaw rate
names = ['vx', 'vy', 'yaw_rate']

def stacked(k):
    # frames t-k+1..t of the same episode, the first one repeated at the start
    out = [obs]
    prev = obs
    for _ in range(k - 1):
        shifted = np.vstack([prev[:1], prev[:-1]])
        same = np.r_[False, ep[1:] == ep[:-1]]
        prev = np.where(same[:, None], shifted, prev)
        out.insert(0, prev)
    return np.hstack(out)

rng = np.random.default_rng(0)
eps = np.unique(ep)
test_eps = set(rng.choice(eps, max(1, len(eps) // 5), replace=False).tolist())
te = np.array([e in test_eps for e in ep])

def fit(x, y, steps=4000, h=256, lr=1e-3, bs=512):
    mu, sd = x[~te].mean(0), x[~te].std(0) + 1e-3
    x = (x - mu) / sd
    ym, ys = y[~te].mean(0), y[~te].std(0) + 1e-6
    yn = (y - ym) / ys
    xtr, ytr = x[~te], yn[~te]
    g = np.random.default_rng(1)
    W = [g.normal(0, 1 / np.sqrt(x.shape[1]), (x.shape[1], h)), np.zeros(h),
         g.normal(0, 1 / np.sqrt(h), (h, h)), np.zeros(h),
         g.normal(0, 1 / np.sqrt(h), (h, y.shape[1])), np.zeros(y.shape[1])]
    W = [w.astype(np.float32) for w in W]
    m = [np.zeros_like(w) for w in W]; v = [np.zeros_like(w) for w in W]
    def fwd(a):
        z1 = a @ W[0] + W[1]; a1 = np.maximum(z1, 0)
        z2 = a1 @ W[2] + W[3]; a2 = np.maximum(z2, 0)
        return z1, a1, z2, a2, a2 @ W[4] + W[5]
    for s in range(1, steps + 1):
        i = g.integers(0, len(xtr), bs)
        a, t_ = xtr[i], ytr[i]
        z1, a1, z2, a2, o = fwd(a)
        d = 2 * (o - t_) / bs
        gW4 = a2.T @ d; gb4 = d.sum(0)
        d2 = (d @ W[4].T) * (z2 > 0)
        gW2 = a1.T @ d2; gb2 = d2.sum(0)
        d1 = (d2 @ W[2].T) * (z1 > 0)
        gW0 = a.T @ d1; gb0 = d1.sum(0)
        for j, gr in enumerate([gW0, gb0, gW2, gb2, gW4, gb4]):
            m[j] = 0.9 * m[j] + 0.1 * gr; v[j] = 0.999 * v[j] + 0.001 * gr * gr
            W[j] -= lr * (m[j] / (1 - 0.9 ** s)) / (np.sqrt(v[j] / (1 - 0.999 ** s)) + 1e-8)
    pred = fwd(x[te])[-1]
    r2 = 1 - ((pred - yn[te]) ** 2).mean(0) / yn[te].var(0)
    return r2

print(f'{ds}: {len(obs)} transitions, {len(eps)} episodes ({len(test_eps)} held out); '
      f'target std vx {y[:,0].std():.3f} vy {y[:,1].std():.3f} yaw {y[:,2].std():.3f}')
for k in ks:
    r2 = fit(stacked(k), y)
    print(f'frames {k:2d}: held-out R² ' + '  '.join(f'{n} {r:.3f}' for n, r in zip(names, r2)))
