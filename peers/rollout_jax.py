#!/usr/bin/env python3
"""JAX (jit + vmap, float64) peer of `forcesweep bench rollouts`, f64 path: closed-loop disturbed rollouts of the
paper arm with gradient projection of s at every step.

What it times: R rollouts advanced together (one `jax.vmap` over rollouts of a per-rollout function whose time
loop is one `jax.lax.scan`, the whole thing under one `jax.jit`), compile time excluded (one warm-up call first),
the median of --reps calls. The figure is rollout-steps per second = R x (steps + 1) / seconds, the count of
src/bench/rollouts.rs (steps = ceil(seconds / dt - 1e-9); the controller runs steps + 1 times, the plant steps
times; per step it also keeps max ||e||, its time and sum ||e||^2, and S(q), as forcesweep's run loop does).

Needs: pip install jax numpy (CPU wheels, ~600 MB installed; not part of CI).
Run:  python rollout_jax.py [--rollouts 256,1024,4096] [--reps 3] [--seconds 0.5]
      python rollout_jax.py --alternate     # forcesweep's f64 figure before each JAX run
      python rollout_jax.py --check [--forcesweep ./forcesweep] [--direction 30] [--seconds 3]
Prints one line per measurement ('[jax] R=... run i: ... M rollout-steps/s', then '[jax] R=... median ...').
--check runs one disturbance with a fixed direction here and through `forcesweep simulate` (a config that is the
same rollout; also `forcesweep montecarlo --cpu` with save_trajectories) and prints the largest |q_jax - q_fs|
over the run. --threads N pins the process to N cores (default: all, XLA's own choice of threads).

Model (docs/math.md, src/model/, src/cpu/): planar 4R arm, relative angles (theta_k = q1 + ... + qk), links
l = 1 m, m = 1 kg, COM at 0.5 m, I = 1/12 kg m^2 about the COM, joint viscous friction B = 5 N m s, a 1 kg point
payload at the tip, gravity 9.81 m/s^2 along -y.
  H  = sum_k m_k Jc_k^T Jc_k + I_k Jw_k^T Jw_k + m_L J^T J        (Jw_k = [1 .. 1 0 .. 0])
  h  = sum_k m_k Jc_k^T (Jc_k' qd) + m_L J^T (J' qd)              (J' qd: point acceleration at qdd = 0)
  g  = g0 (sum_k m_k Jc_k,y^T + m_L J_y^T)
  plant (eq. 29): H qdd = tau + J_F^T F - h - g - B qd    (Cholesky, unrolled)
Study (src/bench/rollouts.rs on src/montecarlo/config.rs defaults): tip held at x_d = [0, 2.2]; q0 from
q_free = [2.2, -1.2] with the last two joints solved on the 'minus' branch; qd0 = 0; dt = 1 ms; |F| = 100 N at the
end of link 2 (link 2, d = 1.0 m), direction uniform in [0, 360) deg (numpy draws here, forcesweep's ChaCha8
streams there: the same distribution, not the same numbers), on from t = 0.2 s (step ceil(0.2/dt - 1e-9) = 200)
to the end; inverse J-bar = H^-1 J^T (J H^-1 J^T)^-1 (dynamically consistent); Kp = 1000, Kv = 80, Kn = 50;
k_g = -20 from t = 0 (every rollout optimised, not paired); S = s(q, end of link 2), weight 1; no friction
compensation; phi_dot = "hessian".
Controller (eq. 33, src/cpu/control.rs):
  tau = H ( Jb (xdd_d + Kv ed + Kp e - J' qd) + N (phid + Kn (phi - qd)) ) + h + g,  N = I - Jb J,
  phi = k_g K grad S (K = I),  phid = k_g K (grad S(q + h qd) - grad S(q - h qd)) / (2 h), h = HESS_STEP = 1e-4,
  s = sigma_max(J H^-1 J_F^T) by the closed 2x2 form forcesweep uses; grad S by jax.grad of that closed form
  (reverse mode through the unrolled Cholesky; forcesweep uses its analytic u1^T (dD/dq) v1).
Integration (src/sim/run.rs): classical RK4, tau and J_F(q_k)^T F held over the step (zero-order hold).
"""
import argparse
import math
import os
import subprocess
import sys
import tempfile
import time


def _early_threads():
    # --threads N: pin this process to N cores before jax is imported (XLA sizes its CPU thread pool to them)
    for i, a in enumerate(sys.argv):
        if a == "--threads" and i + 1 < len(sys.argv):
            n = int(sys.argv[i + 1])
        elif a.startswith("--threads="):
            n = int(a.split("=", 1)[1])
        else:
            continue
        os.sched_setaffinity(0, sorted(os.sched_getaffinity(0))[:n])


_early_threads()


def _early_devices():
    # --devices N: N XLA CPU devices (one execution thread each); the rollouts are sharded across them
    for i, a in enumerate(sys.argv):
        if a == "--devices" and i + 1 < len(sys.argv):
            n = int(sys.argv[i + 1])
        elif a.startswith("--devices="):
            n = int(a.split("=", 1)[1])
        else:
            continue
        if n > 1:
            os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") +
                                       f" --xla_force_host_platform_device_count={n}").strip()


_early_devices()

import numpy as np  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

jax.config.update("jax_enable_x64", True)

# ------------------------------------------------------------------ the paper arm (Appendix A) and the study
N = 4
LEN = [1.0] * N
MASS = [1.0] * N
COM = [0.5] * N
IZZ = [1.0 / 12.0] * N
FRIC = [5.0] * N
PAYLOAD = 1.0
G0 = 9.81

DT = 1e-3
XD = (0.0, 2.2)
Q_FREE = (2.2, -1.2)
KP, KV, KN = 1000.0, 80.0, 50.0
KG = -20.0
HESS_STEP = 1e-4
MAGNITUDE = 100.0
ONSET = 0.2
F_LINK, F_DIST = 1, 1.0  # 0-based link 1 = link 2, at 1.0 m: the end of link 2 (force point and optimised point)


VECTOR_TRIG = os.environ.get("ROLLOUT_JAX_VECTOR_TRIG", "1") == "1"


def step_at(t, dt):
    """The first step whose start time is at or after t (src/sim/system.rs)."""
    return max(int(math.ceil(t / dt - 1e-9)), 0)


def steps_of(seconds, dt=DT):
    return int(math.ceil(seconds / dt - 1e-9))


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def initial_q():
    """q0: q_free, then the last two joints solved onto x_d on the 'minus' branch (src/cpu/ik.rs)."""
    q1, q2 = Q_FREE
    bx = LEN[0] * math.cos(q1) + LEN[1] * math.cos(q1 + q2)
    by = LEN[0] * math.sin(q1) + LEN[1] * math.sin(q1 + q2)
    a, b = LEN[2], LEN[3]
    rx, ry = XD[0] - bx, XD[1] - by
    c = (rx * rx + ry * ry - a * a - b * b) / (2 * a * b)
    qn = -math.acos(c)
    qn1 = math.atan2(ry, rx) - math.atan2(b * math.sin(qn), a + b * math.cos(qn)) - (q1 + q2)
    return np.array([q1, q2, wrap(qn1), qn])


# ------------------------------------------------------------------ kinematics and dynamics (scalar style:
# every quantity is a 0-d value per rollout, so that under vmap each is one (R,) vector and XLA fuses the lot)
def kin(q):
    if VECTOR_TRIG:
        # one sin and one cos over the n absolute angles (XLA then does not copy them into every fusion)
        th = jnp.cumsum(jnp.stack(q))
        cv, sv = jnp.cos(th), jnp.sin(th)
        c, s = [cv[k] for k in range(N)], [sv[k] for k in range(N)]
    else:
        th, c, s = 0.0, [], []
        for k in range(N):
            th = th + q[k]
            c.append(jnp.cos(th))
            s.append(jnp.sin(th))
    px, py = [0.0], [0.0]
    for k in range(N):
        px.append(px[-1] + LEN[k] * c[k])
        py.append(py[-1] + LEN[k] * s[k])
    return c, s, px, py


def point(kn, i, d):
    c, s, px, py = kn
    return px[i] + d * c[i], py[i] + d * s[i]


def point_jac(kn, i, d):
    """J of the point at distance d on link i (0-based): rows x, y; columns j > i are zero (eq. 8)."""
    _, _, px, py = kn
    rx, ry = point(kn, i, d)
    jx = [-(ry - py[j]) if j <= i else 0.0 for j in range(N)]
    jy = [(rx - px[j]) if j <= i else 0.0 for j in range(N)]
    return jx, jy


def point_acc(kn, qd, i, d):
    """J' qd of the point: its acceleration at qdd = 0."""
    c, s, _, _ = kn
    w, ax, ay = 0.0, 0.0, 0.0
    for j in range(i + 1):
        w = w + qd[j]
        r = d if j == i else LEN[j]
        ax = ax - r * w * w * c[j]
        ay = ay - r * w * w * s[j]
    return ax, ay


def bodies(kn):
    """(mass, Jx, Jy, link) of every point mass: the COMs and the payload."""
    out = []
    for k in range(N):
        jx, jy = point_jac(kn, k, COM[k])
        out.append((MASS[k], jx, jy, k, COM[k]))
    jx, jy = point_jac(kn, N - 1, LEN[N - 1])
    out.append((PAYLOAD, jx, jy, N - 1, LEN[N - 1]))
    return out


def inertia(bs):
    H = [[0.0] * N for _ in range(N)]
    for a in range(N):
        for b in range(a, N):
            v = 0.0
            for m, jx, jy, _, _ in bs:
                if m != 0.0 and not (isinstance(jx[a], float) or isinstance(jx[b], float)):
                    v = v + m * (jx[a] * jx[b] + jy[a] * jy[b])
            for k in range(N):
                if a <= k and b <= k:
                    v = v + IZZ[k]
            H[a][b] = v
            H[b][a] = v
    return H


def coriolis_gravity(kn, bs, qd):
    """h(q, qd) + g(q)."""
    hg = [0.0] * N
    for m, jx, jy, i, d in bs:
        ax, ay = point_acc(kn, qd, i, d)
        for a in range(i + 1):
            hg[a] = hg[a] + m * (jx[a] * ax + jy[a] * (ay + G0))
    return hg


def chol(H):
    L = [[0.0] * N for _ in range(N)]
    for j in range(N):
        v = H[j][j]
        for k in range(j):
            v = v - L[j][k] * L[j][k]
        L[j][j] = jnp.sqrt(v)
        inv = 1.0 / L[j][j]
        for i in range(j + 1, N):
            v = H[i][j]
            for k in range(j):
                v = v - L[i][k] * L[j][k]
            L[i][j] = v * inv
    return L


def chol_solve(L, b):
    y = [0.0] * N
    for i in range(N):
        v = b[i]
        for k in range(i):
            v = v - L[i][k] * y[k]
        y[i] = v / L[i][i]
    x = [0.0] * N
    for i in reversed(range(N)):
        v = y[i]
        for k in range(i + 1, N):
            v = v - L[k][i] * x[k]
        x[i] = v / L[i][i]
    return x


def matvec(A, v):
    return [sum_(A[i][j] * v[j] for j in range(len(v))) for i in range(len(A))]


def sum_(it):
    acc = 0.0
    for x in it:
        acc = acc + x
    return acc


def sigma_max2(p, q, r, s):
    """Largest singular value of [[p, q], [r, s]], forcesweep's closed form (src/cpu/inverse.rs)."""
    half = 0.5 * (p * p + q * q + r * r + s * s)
    d1 = 0.5 * (p * p + q * q - r * r - s * s)
    off = p * r + q * s
    return jnp.sqrt(half + jnp.hypot(d1, off))


def sensitivity(q):
    """S(q) = s(q, end of link 2) = sigma_max(J H^-1 J_F^T) (eq. 31)."""
    kn = kin(q)
    bs = bodies(kn)
    L = chol(inertia(bs))
    jx, jy = bs[-1][1], bs[-1][2]  # the tip Jacobian
    fx, fy = point_jac(kn, F_LINK, F_DIST)
    ax = chol_solve(L, fx)  # H^-1 J_F^T, column x
    ay = chol_solve(L, fy)
    d = [sum_(j[k] * a[k] for k in range(N)) for j in (jx, jy) for a in (ax, ay)]
    return sigma_max2(*d)


s_and_grad = jax.value_and_grad(lambda q: sensitivity(q))
grad_s = jax.grad(lambda q: sensitivity(q))


def controller(q, qd, kg):
    """tau of eq. 33 with J-bar, ||e|| and S(q)."""
    kn = kin(q)
    bs = bodies(kn)
    H = inertia(bs)
    L = chol(H)
    hg = coriolis_gravity(kn, bs, qd)
    _, jx, jy, _, _ = bs[-1]
    xx, xy = point(kn, N - 1, LEN[N - 1])
    jdx, jdy = point_acc(kn, qd, N - 1, LEN[N - 1])
    # J-bar = H^-1 J^T (J H^-1 J^T)^-1
    bx = chol_solve(L, jx)
    by = chol_solve(L, jy)
    g11 = sum_(jx[k] * bx[k] for k in range(N))
    g12 = sum_(jx[k] * by[k] for k in range(N))
    g21 = sum_(jy[k] * bx[k] for k in range(N))
    g22 = sum_(jy[k] * by[k] for k in range(N))
    det = g11 * g22 - g12 * g21
    i11, i12, i21, i22 = g22 / det, -g12 / det, -g21 / det, g11 / det
    jb0 = [bx[k] * i11 + by[k] * i21 for k in range(N)]  # column 0 of J-bar
    jb1 = [bx[k] * i12 + by[k] * i22 for k in range(N)]
    ex, ey = XD[0] - xx, XD[1] - xy
    edx = -sum_(jx[k] * qd[k] for k in range(N))
    edy = -sum_(jy[k] * qd[k] for k in range(N))
    tx = KV * edx + KP * ex - jdx
    ty = KV * edy + KP * ey - jdy
    # phi, phid from grad S at q and q +- h qd
    qv = jnp.stack(q)
    qdv = jnp.stack(qd)
    s0, g0 = s_and_grad(qv)
    gp = grad_s(qv + HESS_STEP * qdv)
    gm = grad_s(qv - HESS_STEP * qdv)
    phi = kg * g0
    phid = kg * (gp - gm) / (2.0 * HESS_STEP)
    v = [phid[k] + KN * (phi[k] - qd[k]) for k in range(N)]
    jvx = sum_(jx[k] * v[k] for k in range(N))
    jvy = sum_(jy[k] * v[k] for k in range(N))
    acc = [jb0[k] * tx + jb1[k] * ty + v[k] - (jb0[k] * jvx + jb1[k] * jvy) for k in range(N)]
    tau = [t + hg[k] for k, t in enumerate(matvec(H, acc))]
    return tau, jnp.sqrt(ex * ex + ey * ey), s0


def external_torque(q, f):
    jx, jy = point_jac(kin(q), F_LINK, F_DIST)
    return [jx[k] * f[0] + jy[k] * f[1] for k in range(N)]


def forward_dynamics(q, qd, tau):
    kn = kin(q)
    bs = bodies(kn)
    L = chol(inertia(bs))
    hg = coriolis_gravity(kn, bs, qd)
    return chol_solve(L, [tau[k] - hg[k] - FRIC[k] * qd[k] for k in range(N)])


def rk4(q, qd, tau):
    h = DT
    ax = lambda a, s, b: [a[i] + s * b[i] for i in range(N)]  # noqa: E731
    k1a = forward_dynamics(q, qd, tau)
    q2, v2 = ax(q, 0.5 * h, qd), ax(qd, 0.5 * h, k1a)
    k2a = forward_dynamics(q2, v2, tau)
    q3, v3 = ax(q, 0.5 * h, v2), ax(qd, 0.5 * h, k2a)
    k3a = forward_dynamics(q3, v3, tau)
    q4, v4 = ax(q, h, v3), ax(qd, h, k3a)
    k4a = forward_dynamics(q4, v4, tau)
    qn = [q[i] + h / 6.0 * (qd[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]) for i in range(N)]
    vn = [qd[i] + h / 6.0 * (k1a[i] + 2.0 * k2a[i] + 2.0 * k3a[i] + k4a[i]) for i in range(N)]
    return qn, vn


def make_rollout(steps, on_step, keep_q):
    """One rollout (q0 (N,), force (2,)) -> statistics [and q at every step]."""

    def rollout(q0, force):
        def body(carry, k):
            q, qd, max_e, t_max, sum_e2, bad = carry
            ql, qdl = [q[i] for i in range(N)], [qd[i] for i in range(N)]
            tau, e, _s = controller(ql, qdl, KG)
            on = (k >= on_step).astype(q.dtype)
            ext = external_torque(ql, (on * force[0], on * force[1]))
            held = [tau[i] + ext[i] for i in range(N)]
            qn, vn = rk4(ql, qdl, held)
            qn, vn = jnp.stack(qn), jnp.stack(vn)
            better = e > max_e
            max_e = jnp.where(better, e, max_e)
            t_max = jnp.where(better, k * DT, t_max)
            bad = bad | ~jnp.all(jnp.isfinite(qn) & jnp.isfinite(vn)) | jnp.any(jnp.abs(vn) > 1e4)
            return (qn, vn, max_e, t_max, sum_e2 + e * e, bad), (q if keep_q else None)

        zero = jnp.zeros((), q0.dtype)
        init = (q0, jnp.zeros_like(q0), zero, zero, zero, jnp.zeros((), bool))
        (q, qd, max_e, t_max, sum_e2, bad), qs = jax.lax.scan(body, init, jnp.arange(steps))
        # the controller's last evaluation at step `steps` (logged by forcesweep, not integrated)
        _, e, s_end = controller([q[i] for i in range(N)], [qd[i] for i in range(N)], KG)
        better = e > max_e
        max_e = jnp.where(better, e, max_e)
        t_max = jnp.where(better, steps * DT, t_max)
        stats = dict(q=q, qd=qd, max_e=max_e, t_max=t_max, rms_e=jnp.sqrt((sum_e2 + e * e) / (steps + 1)),
                     final_e=e, s_end=s_end, bad=bad)
        if keep_q:
            stats["qs"] = jnp.concatenate([qs, q[None]], 0)
        return stats

    return rollout


def batch_fn(steps, keep_q=False):
    return jax.jit(jax.vmap(make_rollout(steps, step_at(ONSET, DT), keep_q)))


def forces_for(directions_deg):
    a = np.radians(np.asarray(directions_deg, float))
    return np.stack([MAGNITUDE * np.cos(a), MAGNITUDE * np.sin(a)], 1)


# ------------------------------------------------------------------ correctness against forcesweep
def read_csv(path):
    with open(path) as f:
        head = f.readline().strip().split(",")
        data = np.array([[float(x) for x in line.split(",")] for line in f if line.strip()])
    return head, data


def check(args):
    steps = steps_of(args.seconds)
    q0 = initial_q()
    f = forces_for([args.direction])[0]
    t0 = time.perf_counter()
    out = batch_fn(steps, keep_q=True)(jnp.asarray(q0[None]), jnp.asarray(f[None]))
    qs = np.asarray(out["qs"][0])
    print(f"[check] jax: {steps} steps in {time.perf_counter() - t0:.1f} s (with compilation); "
          f"max|e| {float(out['max_e'][0]):.9f} m at {float(out['t_max'][0]):.3f} s, "
          f"final |e| {float(out['final_e'][0]):.9f}, s_end {float(out['s_end'][0]):.9f}")
    tmp = tempfile.mkdtemp(prefix="rollout_jax_check_", dir=os.path.dirname(os.path.abspath(__file__)))
    cfg = os.path.join(tmp, "sim.toml")
    with open(cfg, "w") as fh:
        fh.write(f"""arm = "paper"
dt = {DT!r}
duration = {args.seconds!r}
inverse = "dyn"
kp = {KP!r}
kv = {KV!r}
kn = {KN!r}
compensate_friction = false
phi_dot = "hessian"
[initial]
q_free = [{Q_FREE[0]!r}, {Q_FREE[1]!r}]
branch = "minus"
[trajectory]
kind = "hold"
point = [{XD[0]!r}, {XD[1]!r}]
[[forces]]
at = "2:1.0"
force = [{float(f[0])!r}, {float(f[1])!r}]
on = {ONSET!r}
[[optimise]]
at = "2:1.0"
weight = 1.0
[[gain]]
t = 0.0
kg = {KG!r}
""")
    subprocess.run([args.forcesweep, "simulate", "--config", cfg, "--out", os.path.join(tmp, "sim")],
                   check=True, stdout=subprocess.DEVNULL, env=dict(os.environ, XDG_RUNTIME_DIR=os.environ.get("XDG_RUNTIME_DIR", "/tmp/xdg-runtime-0")))
    head, data = read_csv(os.path.join(tmp, "sim", "trajectory.csv"))
    qcols = [head.index(f"q{i + 1}") for i in range(N)]
    qfs = data[:, qcols]
    assert qfs.shape == qs.shape, (qfs.shape, qs.shape)
    d = np.abs(qs - qfs)
    k = np.unravel_index(np.argmax(d), d.shape)
    print(f"[check] simulate (trajectory.csv, %.12e): max|q_jax - q_fs| = {d.max():.3e} rad "
          f"(step {k[0]}, joint {k[1] + 1}); at t = 0: {d[0].max():.1e}; at the end: {d[-1].max():.3e}; "
          f"|q_end - q0| = {np.abs(qs[-1] - qs[0]).max():.3f} rad")
    # the same rollout as a one-disturbance study on the f64 path (full-precision CSV)
    study = os.path.join(tmp, "study.toml")
    with open(study, "w") as fh:
        fh.write(f"""duration = {args.seconds!r}
rollouts = 1
paired = false
save_trajectories = [0]
trajectory_every = 1
[force]
magnitude = {MAGNITUDE!r}
direction = {float(args.direction)!r}
link = 2
position = 1.0
onset = {ONSET!r}
""")
    subprocess.run([args.forcesweep, "montecarlo", "--config", study, "--cpu", "--out", os.path.join(tmp, "mc")],
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    tdir = os.path.join(tmp, "mc", "trajectories")
    name = sorted(os.listdir(tdir))[0]
    head, data = read_csv(os.path.join(tdir, name))
    qmc = data[:, [head.index(f"q{i + 1}") for i in range(N)]]
    d2 = np.abs(qs - qmc)
    k2 = np.unravel_index(np.argmax(d2), d2.shape)
    print(f"[check] montecarlo --cpu ({name}, full precision): max|q_jax - q_fs| = {d2.max():.3e} rad "
          f"(step {k2[0]}, joint {k2[1] + 1}); simulate vs montecarlo: {np.abs(qfs - qmc).max():.1e}")
    with open(os.path.join(tmp, "mc", "rollouts.csv")) as fh:
        hdr, row = fh.readline().strip().split(","), fh.readline().strip().split(",")
    r = dict(zip(hdr, row))
    me = float(r.get("max_e", "nan"))
    print(f"[check] montecarlo row: max_e {me!r} vs jax {float(out['max_e'][0])!r} "
          f"(diff {abs(me - float(out['max_e'][0])):.1e})")
    print(f"[check] files in {tmp}")


# ------------------------------------------------------------------ speed
def bench(args):
    steps = steps_of(args.seconds)
    q0 = initial_q()
    rng = np.random.default_rng(1)
    print(f"[jax] jax {jax.__version__}, backend {jax.default_backend()}, devices {jax.devices()}, "
          f"cpus {len(os.sched_getaffinity(0))}, XLA_FLAGS={os.environ.get('XLA_FLAGS', '')!r}")
    for R in [int(x) for x in str(args.rollouts).split(",")]:
        fn = batch_fn(steps)
        qb = jnp.asarray(np.tile(q0, (R, 1)))
        fb = jnp.asarray(forces_for(rng.uniform(0.0, 360.0, R)))
        if args.devices > 1:
            # shard the rollout axis over the CPU devices; jit partitions the vmapped scan accordingly
            mesh = jax.sharding.Mesh(np.array(jax.devices()[: args.devices]), ("r",))
            sh = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("r"))
            qb, fb = jax.device_put(qb, sh), jax.device_put(fb, sh)
        t0 = time.perf_counter()
        fn.lower(qb, fb).compile()
        tc = time.perf_counter() - t0
        jax.block_until_ready(fn(qb, fb))  # warm-up
        rates, fs_rates = [], []
        for i in range(args.reps):
            if args.alternate:
                fs_rates.append(forcesweep_bench(args, R, i))
            c0, t0 = time.process_time(), time.perf_counter()
            out = jax.block_until_ready(fn(qb, fb))
            dt, dc = time.perf_counter() - t0, time.process_time() - c0
            rate = R * (steps + 1) / dt
            rates.append(rate)
            print(f"[jax] R={R} dev={args.devices} steps={steps} run {i + 1}: {dt:.3f} s, {rate / 1e6:.4f} M rollout-steps/s "
                  f"(process CPU time / wall {dc / dt:.2f}, {R * (steps + 1) / dc / 1e6:.4f} M per CPU-second; "
                  f"diverged {int(np.asarray(out['bad']).sum())})", flush=True)
        print(f"[jax] R={R} process threads {len(os.listdir('/proc/self/task'))} (OS threads of this process after "
              f"the runs; XLA's CPU client sizes its pool to the {len(os.sched_getaffinity(0))} cores it may use)", flush=True)
        print(f"[jax] R={R} dev={args.devices} median {np.median(rates) / 1e6:.4f} M rollout-steps/s over {args.reps} runs "
              f"(compile {tc:.1f} s)", flush=True)
        if fs_rates:
            print(f"[forcesweep] R={R} median {np.median(fs_rates) / 1e6:.4f} M rollout-steps/s over {args.reps} runs "
                  f"(f64 path; jax/forcesweep {np.median(rates) / np.median(fs_rates):.2f})", flush=True)


def forcesweep_bench(args, R, i):
    """One `forcesweep bench rollouts --json` with R rollouts on its f64 path (the GPU part, on lavapipe, runs
    first and is reported on the side)."""
    import json
    cmd = [args.forcesweep, "bench", "rollouts", "--json", "--cpu-rollouts", str(R), "--seconds", str(args.seconds)]
    env = dict(os.environ, XDG_RUNTIME_DIR=os.environ.get("XDG_RUNTIME_DIR", "/tmp/xdg-runtime-0"))
    env.pop("XLA_FLAGS", None)
    res = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True, env=env,
                                    preexec_fn=lambda: os.sched_setaffinity(0, range(os.cpu_count()))).stdout)
    c, g = res["cpu"], res.get("gpu")
    gtxt = f"; gpu {g['steps_per_s'] / 1e6:.3f} M/s ({g['rollouts']} rollouts, {g['adapter']})" if g else ""
    print(f"[forcesweep] R={c['rollouts']} run {i + 1}: {c['elapsed_s']:.3f} s, {c['steps_per_s'] / 1e6:.4f} M "
          f"rollout-steps/s (f64, {c['threads']} threads{gtxt}); {' '.join(cmd[1:])}", flush=True)
    return c["steps_per_s"]


def main():
    ap = argparse.ArgumentParser(description="JAX (jit + vmap, float64) peer of `forcesweep bench rollouts` (f64 path); "
                                 "see the module docstring")
    ap.add_argument("--rollouts", default="256,1024,4096", help="R, or a comma list of R values")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=0.5, help="simulated seconds per rollout (1 ms steps)")
    ap.add_argument("--threads", type=int, default=None, help="pin to this many cores (default: all; XLA's thread pool follows)")
    ap.add_argument("--devices", type=int, default=1,
                    help="shard the rollouts over this many XLA CPU devices (default 1: plain jit + vmap)")
    ap.add_argument("--alternate", action="store_true",
                    help="before each timed JAX run, run `forcesweep bench rollouts --json --cpu-rollouts R` (f64)")
    ap.add_argument("--check", action="store_true", help="compare one rollout with forcesweep's f64 run")
    ap.add_argument("--direction", type=float, default=30.0, help="--check: force direction (deg from +x)")
    ap.add_argument("--forcesweep", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "target",
                                                         "release", "forcesweep"))
    args = ap.parse_args()
    if args.check:
        check(args)
    else:
        bench(args)


if __name__ == "__main__":
    main()
