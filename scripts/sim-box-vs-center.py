#!/usr/bin/python3
# Does the bounding box (4 edges) time a bounce better than the box centre? A 2-D orthographic
# simulation of tumbling drops (rigid-body impulse with restitution and friction at the lowest
# vertex), 240 fps, half-frame exposure blur, pixel masks with noise, integer boxes, and the
# pipeline's estimator (per-coordinate pre/post lines, one least-squares meeting time; k = 4).
# Symmetric shapes (cube, slab) against lopsided ones (hammer, L). numpy only; about 2 min.
#   /usr/bin/python3 scripts/sim-box-vs-center.py [SEED]
# See docs/eval.md, "center against bbox".
import numpy as np, sys
rng = np.random.default_rng(int(sys.argv[1]) if len(sys.argv) > 1 else 1)
G = 9.81
def poly_rect(w, h, cx=0, cy=0):
    return np.array([[cx-w/2, cy-h/2], [cx+w/2, cy-h/2], [cx+w/2, cy+h/2], [cx-w/2, cy+h/2]])
SHAPES = {
  "cube":   [poly_rect(0.10, 0.10)],
  "slab":   [poly_rect(0.15, 0.08)],
  "hammer": [poly_rect(0.22, 0.025, 0.0, 0.0), poly_rect(0.05, 0.08, 0.085, 0.0)],
  "L":      [poly_rect(0.14, 0.04, 0.0, 0.0), poly_rect(0.04, 0.10, -0.05, 0.07)],
}
def com_and_inertia(parts):
    A = [p[1,0]-p[0,0] for p in parts]; B = [p[2,1]-p[1,1] for p in parts]
    m = np.array([a*b for a, b in zip(A, B)]); c = np.array([p.mean(0) for p in parts])
    com = (m[:, None]*c).sum(0)/m.sum()
    I = sum(mi*((a*a+b*b)/12 + ((ci-com)**2).sum()) for mi, a, b, ci in zip(m, A, B, c))
    return com, I/m.sum()
def rot(t): c, s = np.cos(t), np.sin(t); return np.array([[c, -s], [s, c]])
def simulate(parts, v0, w0, e=0.5, mu=0.5):
    com, k2 = com_and_inertia(parts)
    verts = np.vstack(parts) - com
    parts0 = [p - com for p in parts]
    # state at first contact: choose angle, place lowest vertex at y=0
    th = rng.uniform(0, 2*np.pi)
    low = (verts @ rot(th).T)[:, 1].min()
    x = np.array([0.0, -low]); v = np.array(v0, float); w = w0
    # pre-contact: ballistic back in time; post: impulse at lowest vertex
    r = (verts @ rot(th).T)[np.argmin((verts @ rot(th).T)[:, 1])]
    vc = v + w*np.array([-r[1], r[0]])  # contact point velocity
    # impulse: normal with restitution, tangential friction (sticking if possible)
    def K(n):  # effective inverse mass along n (unit mass)
        rn = r[0]*n[1]-r[1]*n[0]; return 1 + rn*rn/k2
    jn = -(1+e)*vc[1]/K(np.array([0, 1.0]))
    jt_stick = -vc[0]/K(np.array([1.0, 0]))
    jt = np.clip(jt_stick, -mu*jn, mu*jn)
    J = np.array([jt, jn])
    v1 = v + J; w1 = w + (r[0]*J[1]-r[1]*J[0])/k2
    def pose(t):
        if t < 0: return x + v*t + 0.5*np.array([0, -G])*t*t, th + w*t
        return x + v1*t + 0.5*np.array([0, -G])*t*t, th + w1*t
    return parts0, pose
def render_box(parts0, pose, t, px_m, exposure, ss=4):
    # coverage-thresholded box: sample the exposure, rasterise the union of parts
    ts = t + exposure*((np.arange(8)+0.5)/8-0.5)
    # grid around
    polys = []
    for tt in ts:
        c, a = pose(tt); R = rot(a)
        polys.append([(p @ R.T + c)*px_m for p in parts0])
    allv = np.vstack([np.vstack(p) for p in polys])
    x0, y0 = np.floor(allv.min(0))-2; x1, y1 = np.ceil(allv.max(0))+2
    gx = np.arange(x0, x1, 1/ss)+0.5/ss; gy = np.arange(y0, y1, 1/ss)+0.5/ss
    X, Y = np.meshgrid(gx, gy)
    cov = np.zeros_like(X)
    for pl in polys:
        inside = np.zeros_like(X, bool)
        for p in pl:  # convex rect: inside all 4 half-planes
            ok = np.ones_like(X, bool)
            for i in range(4):
                a, b = p[i], p[(i+1) % 4]
                ok &= (b[0]-a[0])*(Y-a[1]) - (b[1]-a[1])*(X-a[0]) >= 0
            inside |= ok
        cov += inside
    cov /= len(polys)
    # pixel coverage
    H, W = cov.shape[0]//ss, cov.shape[1]//ss
    pc = cov[:H*ss, :W*ss].reshape(H, ss, W, ss).mean((1, 3))
    pc += rng.normal(0, 0.08, pc.shape)
    m = pc > 0.5
    if not m.any(): return None
    ys, xs = np.nonzero(m)
    # image y down: flip sign of world y
    return np.array([x0+xs.min(), -(y0+ys.max()+1), x0+xs.max()+1, -(y0+ys.min())])
def fit(t, y, ref):
    A = np.vstack([np.ones_like(t), t-ref]).T; return np.linalg.lstsq(A, y, rcond=None)[0]
def meet(pre, post, ref):
    da = pre[:, 0]-post[:, 0]; db = pre[:, 1]-post[:, 1]; return ref - (da*db).sum()/(db*db).sum()
def trial(shape, px_m):
    parts = SHAPES[shape]
    v0 = (rng.uniform(-1.5, 1.5), -rng.uniform(3, 6)); w0 = rng.uniform(-15, 15)
    parts0, pose = simulate(parts, v0, w0)
    dt = 1/240; phase = rng.uniform(0, dt); k = 4
    te = -phase  # last frame before contact
    times = te + dt*np.arange(-k+1, k+1)
    boxes = [render_box(parts0, pose, t, px_m, 0.5*dt) for t in times]
    if any(b is None for b in boxes): return None
    B = np.array(boxes)
    out = {}
    for name, D in (("center", np.vstack([(B[:, 0]+B[:, 2])/2, (B[:, 1]+B[:, 3])/2]).T), ("bbox", B)):
        pre = np.array([fit(times[:k], D[:k, d], te) for d in range(D.shape[1])])
        post = np.array([fit(times[k:], D[k:, d], te) for d in range(D.shape[1])])
        out[name] = np.clip(meet(pre, post, te), te, te+dt)*1e3
    return out
for shape in SHAPES:
    for px_m in (150, 600):
        r = [trial(shape, px_m) for _ in range(150)]; r = [x for x in r if x]
        c = np.abs([x["center"] for x in r]); b = np.abs([x["bbox"] for x in r])
        print(f"{shape:7s} {px_m:4d}px/m n={len(r)} center mean {c.mean():.3f} med {np.median(c):.3f} | bbox mean {b.mean():.3f} med {np.median(b):.3f}  bbox better {np.mean(b<c):.2f}")
