#!/usr/bin/env python3
"""JAX (jit + vmap, float64) peer of `forcesweep bench rollouts --arm panda`: the controller of
the project's Pinocchio peer rollout_pinocchio_panda.py over many disturbed Panda rollouts at once.

What it times: R rollouts advanced together (one `jax.vmap` over rollouts of a per-rollout function whose time
loop is one `jax.lax.scan`, all under one `jax.jit`), compile time excluded (one warm-up call first), the median
of --reps calls. The figure is rollout-steps per second = R x steps / seconds (one step: the controller once, the
plant's four RK4 stages), the unit of the Pinocchio peer's steps/s (there R = 1).
Here it is slower than the Pinocchio loop it batches (docs/benchmarks.md): XLA's CPU compiler runs this graph of
about 9 000 scalar operations per step badly inside loops (the RK4 stages 2-4 are one lax.scan body, since
unrolled they take minutes to compile).

Needs: pip install jax numpy (CPU wheels; not part of CI); --check also `pin`.
Run:  python rollout_jax_panda.py [--rollouts 16,64] [--steps 500] [--reps 3]
      python rollout_jax_panda.py --check       # one rollout against the Pinocchio Python loop, 0.5 s
Prints '[jax-panda] R=... median ... M rollout-steps/s' per R; --check prints the largest |q_jax - q_pin| over
the 500 steps and at the end, and exits 1 above 1e-9 rad.

The study, as in rollout_pinocchio_panda.py: the Panda of ../robots/panda.urdf, fingers locked at 0, tip = origin
of panda_hand held at its position at the ready pose q0 = [0, -0.785398, 0, -2.356194, 0, 1.570796, 0.785398],
qd0 = 0; a 30 N force at the origin of panda_link4 from t = 0, its direction uniform on the sphere per rollout
(numpy, seeded; --check uses the Pinocchio peer's [0, 30, 0]); dt = 1 ms.
Controller (task-space PD with the dynamically consistent inverse and null-space damping, no gradient of s):
  Jbar = H^-1 J^T (J H^-1 J^T)^-1, N = I - Jbar J,
  a = Jbar (Kp (x_d - x) - Kv J qd - Jdot qd) + N (-Kn qd),  tau = H a + h(q, qd)   (Kp 1000, Kv 80, Kn 50)
Plant: qdd = H^-1 (tau + J_F^T F - h(q, qd)), no joint friction (Pinocchio's aba ignores the URDF's damping, so
the peer's plant has none), tau held over the step, classical RK4.
Mathematics (written once, in scalar style: every quantity a 0-d value per rollout, so that under vmap each is
one (R,) vector; the chain's constants folded where they are 0 or +-1), shared with sweep_numpy_panda.py (the
URDF reader, forward kinematics, J, CRBA for H, the LTL factorisation): h(q, qd) (Coriolis, centrifugal and
gravity) by the recursive Newton-Euler algorithm in the body frames (q_dd = 0, the base accelerated by -g);
Jdot qd of the tip from the joint-origin velocities in the world frame; the solves with H through H = L^T L.
"""
import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import sweep_numpy_panda as sp  # noqa: E402

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

jax.config.update("jax_enable_x64", True)

lin, mul, cross, sub3, dot = sp.lin, sp.mul, sp.cross, sp.sub3, sp.dot
URDF = sp.URDF
Q0 = [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398]
KP, KV, KN, DT, G0 = 1000.0, 80.0, 50.0, 1e-3, 9.81
PUSH = 30.0


def barrier(tree):
    """jax.lax.optimization_barrier on the array leaves of tree (the folded constants stay Python floats).
    Without these XLA's fusion duplicates the long chains of scalar operations into every consumer and the
    step runs orders of magnitude slower."""
    if not BARRIERS:
        return tree
    leaves, tdef = jax.tree_util.tree_flatten(tree)
    idx = [i for i, x in enumerate(leaves) if not isinstance(x, float)]
    got = jax.lax.optimization_barrier([leaves[i] for i in idx])
    for i, x in zip(idx, got):
        leaves[i] = x
    return jax.tree_util.tree_unflatten(tdef, leaves)


BARRIERS = os.environ.get("ROLLOUT_JAX_BARRIERS", "1") == "1"


class Dynamics:
    def __init__(self, ch):
        self.ch = ch
        self.k = sp.Kernel(ch)
        self.n = ch.n

    def motion_to_child(self, w, v, i):
        """A motion vector (w, v at the origin) of body i-1's frame in body i's frame."""
        k = self.k
        C, t = k.C[i], k.t[i]
        c, s = self.cq[i], self.sq[i]
        wt = cross(w, t) if any(t) else [0.0, 0.0, 0.0]
        v = [lin([(1, 1.0, v[a]), (1, 1.0, wt[a])]) for a in range(3)]
        out = []
        for x in (w, v):
            u = [lin([(1, C[b][a], x[b]) for b in range(3)]) for a in range(3)]  # C^T x
            out.append([lin([(1, c, u[0]), (1, s, u[1])]), lin([(1, c, u[1]), (-1, s, u[0])]), u[2]])
        return out

    def inertia_apply(self, i, w, v):
        """(I w + h x v, m v - h x w) of body i's constant spatial inertia."""
        k = self.k
        I, h, m = k.Ib[i], k.hb[i], k.m[i]
        g = lambda a, b: I[sp.SIDX[a, b]]  # noqa: E731
        hv, hw = cross(h, v), cross(h, w)
        L = [lin([(1, g(a, 0), w[0]), (1, g(a, 1), w[1]), (1, g(a, 2), w[2]), (1, 1.0, hv[a])]) for a in range(3)]
        p = [lin([(1, m, v[a]), (-1, 1.0, hw[a])]) for a in range(3)]
        return L, p

    def rnea(self, qd):
        """h(q, qd) = C(q, qd) qd + g(q): RNEA in the body frames with qdd = 0 and the base accelerated by -g."""
        n, k = self.n, self.k
        w, v = [0.0] * 3, [0.0] * 3
        dw, dv = [0.0] * 3, [0.0, 0.0, G0]
        fs = []
        for i in range(n):
            w, v = self.motion_to_child(w, v, i)
            dw, dv = self.motion_to_child(dw, dv, i)
            u = qd[i]
            w = [w[0], w[1], lin([(1, 1.0, w[2]), (1, 1.0, u)])]
            # a_i += v_i x (e_z u): (w x e_z u, v x e_z u), with a x e_z = (a_y, -a_x, 0)
            dw = [lin([(1, 1.0, dw[0]), (1, w[1], u)]), lin([(1, 1.0, dw[1]), (-1, w[0], u)]), dw[2]]
            dv = [lin([(1, 1.0, dv[0]), (1, v[1], u)]), lin([(1, 1.0, dv[1]), (-1, v[0], u)]), dv[2]]
            fn, ff = self.inertia_apply(i, dw, dv)
            Ln, Lf = self.inertia_apply(i, w, v)
            a1, a2, a3 = cross(w, Ln), cross(v, Lf), cross(w, Lf)
            fs.append(([lin([(1, 1.0, fn[a]), (1, 1.0, a1[a]), (1, 1.0, a2[a])]) for a in range(3)],
                       [lin([(1, 1.0, ff[a]), (1, 1.0, a3[a])]) for a in range(3)]))
        tau = [None] * n
        fn, ff = fs[n - 1]
        for i in range(n - 1, -1, -1):
            tau[i] = fn[2]
            if i > 0:
                pn, pf = k.to_parent_force(fn, ff, i, False)
                fn = [lin([(1, 1.0, pn[a]), (1, 1.0, fs[i - 1][0][a])]) for a in range(3)]
                ff = [lin([(1, 1.0, pf[a]), (1, 1.0, fs[i - 1][1][a])]) for a in range(3)]
        return tau

    def jdot_qd(self, frames, x, J, qd):
        """Jdot qd of the tip: its classical acceleration at qdd = 0 (world frame)."""
        n = self.n
        vt = [lin([(1, J[a][i], qd[i]) for i in range(n)]) for a in range(3)]
        w = [0.0] * 3  # angular velocity of body k-1
        od = [0.0] * 3  # velocity of joint k's origin
        acc = [0.0] * 3
        for kk in range(n):
            P, o, _, _ = frames[kk]
            z = P[2]
            if kk > 0:
                _, op, _, _ = frames[kk - 1]
                dvec = sub3(o, op)
                wd = cross(w, dvec)
                od = [lin([(1, 1.0, od[a]), (1, 1.0, wd[a])]) for a in range(3)]
            if kk in self.k.jcols:
                zd = cross(w, z)
                t1 = cross(zd, sub3(x, o))
                t2 = cross(z, sub3(vt, od))
                acc = [lin([(1, 1.0, acc[a]), (1, qd[kk], t1[a]), (1, qd[kk], t2[a])]) for a in range(3)]
            w = [lin([(1, 1.0, w[a]), (1, z[a], qd[kk])]) for a in range(3)]
        return acc

    def state(self, q):
        """Kinematics and the factorised inertia at q (shared by the controller and the first RK4 stage)."""
        n, k = self.n, self.k
        # one cos and one sin over the stacked angles (with one per joint, XLA copies them into every fusion)
        qv = jnp.stack(q)
        cv, sv = jnp.cos(qv), jnp.sin(qv)
        cq, sq = [cv[i] for i in range(n)], [sv[i] for i in range(n)]
        self.cq, self.sq = cq, sq
        frames = barrier(k.kinematics(cq, sq))
        H = barrier(k.inertia(cq, sq))
        L = barrier(sp.ltl(H, n, sqrt=jnp.sqrt))
        return dict(cq=cq, sq=sq, frames=frames, H=H, L=L)

    def use(self, st):
        self.cq, self.sq = st["cq"], st["sq"]
        self.k.cq, self.k.sq = st["cq"], st["sq"]

    def control(self, st, qd, xd):
        n, k = self.n, self.k
        self.use(st)
        frames, H, L = st["frames"], st["H"], st["L"]
        x = k.point(frames, self.ch.tip[0], k.pt)
        J = k.jac(frames, x, k.jcols)
        h = barrier(self.rnea(qd))
        jd = barrier(self.jdot_qd(frames, x, J, qd))
        U = [sp.ltl_solve(L, J[a], n) for a in range(3)]
        X = [sp.ltl_solve_lower(L, U[a], n) for a in range(3)]  # H^-1 J^T, by columns
        A = [dot(U[a], U[b]) for a, b in sp.SYM]
        Jq = [dot(J[a], qd) for a in range(3)]
        # r = task - J w with w = -Kn qd:  Kp e - Kv J qd - Jdot qd + Kn J qd
        e = [lin([(1, 1.0, xd[a]), (-1, 1.0, x[a])]) for a in range(3)]
        r = [lin([(1, KP, e[a]), (1, KN - KV, Jq[a]), (-1, 1.0, jd[a])]) for a in range(3)]
        P, rd = sp.adj_mul(A, [[r[0], 0.0, 0.0], [r[1], 0.0, 0.0], [r[2], 0.0, 0.0]])
        y = [mul(P[a][0], rd) for a in range(3)]
        acc = [lin([(1, -KN, qd[i])] + [(1, X[a][i], y[a]) for a in range(3)]) for i in range(n)]
        tau = [lin([(1, H[i][j], acc[j]) for j in range(n)] + [(1, 1.0, h[i])]) for i in range(n)]
        return tau, h, e

    def accel(self, st, qd, tau, force, h=None):
        """qdd = H^-1 (tau + J_F^T F - h) at the state st (h given when already computed there)."""
        n, k = self.n, self.k
        self.use(st)
        frames, L = st["frames"], st["L"]
        xf = k.point(frames, self.ch.force[0], k.pf)
        JF = k.jac(frames, xf, k.fcols)
        if h is None:
            h = barrier(self.rnea(qd))
        z = [lin([(1, 1.0, tau[i]), (-1, 1.0, h[i])] + [(1, JF[a][i], force[a]) for a in range(3)])
             for i in range(n)]
        return sp.ltl_solve_lower(L, sp.ltl_solve(L, z, n), n)

    def step(self, q, qd, xd, force):
        """One controller evaluation and one RK4 step (tau held): (q, qd) -> (q', qd'), ||e||."""
        n = self.n
        st = self.state(q)
        tau, h, e = self.control(st, qd, xd)
        k1 = self.accel(st, qd, tau, force, h)

        # stages 2..4 as one loop body (a jax.lax.scan over their coefficients), so that XLA compiles the plant
        # once: stage k starts from (q + c dt kq, qd + c dt kv) of the previous stage's derivative (kq, kv)
        def stage(carry, cw):
            kq, kv, sq, sv = carry
            c, w = cw[0], cw[1]
            qs = [lin([(1, 1.0, q[i]), (1, c * DT, kq[i])]) for i in range(n)]
            vs = [lin([(1, 1.0, qd[i]), (1, c * DT, kv[i])]) for i in range(n)]
            ka = jnp.stack(self.accel(self.state(qs), vs, tau, force))
            vs = jnp.stack(vs)
            return (vs, ka, sq + w * vs, sv + w * ka), None

        qd_a, k1_a = jnp.stack(qd), jnp.stack(k1)
        cws = jnp.array([[0.5, 2.0], [0.5, 2.0], [1.0, 1.0]])
        (_, _, sq, sv), _ = jax.lax.scan(stage, (qd_a, k1_a, qd_a, k1_a), cws)
        qn = [lin([(1, 1.0, q[i]), (1, DT / 6.0, sq[i])]) for i in range(n)]
        vn = [lin([(1, 1.0, qd[i]), (1, DT / 6.0, sv[i])]) for i in range(n)]
        return qn, vn, e


def make_batch(dyn, steps, keep_q=False):
    n = dyn.n

    def rollout(q0, xd, force):
        def body(carry, _):
            q, qd = carry
            qn, vn, _e = dyn.step([q[i] for i in range(n)], [qd[i] for i in range(n)],
                                  [xd[a] for a in range(3)], [force[a] for a in range(3)])
            qn, vn = jnp.stack(qn), jnp.stack(vn)
            return (qn, vn), (qn if keep_q else None)

        (q, qd), qs = jax.lax.scan(body, (q0, jnp.zeros_like(q0)), None, length=steps)
        x = dyn_tip(dyn, q)
        err = jnp.sqrt(sum((xd[a] - x[a]) ** 2 for a in range(3)))
        return dict(q=q, qd=qd, err=err, qs=qs) if keep_q else dict(q=q, qd=qd, err=err)

    return jax.jit(jax.vmap(rollout, in_axes=(None, None, 0)))


def dyn_tip(dyn, q):
    st = dyn.state([q[i] for i in range(dyn.n)])
    return dyn.k.point(st["frames"], dyn.ch.tip[0], dyn.k.pt)


def tip_np(dyn, q):
    return np.array([float(x) for x in jax.jit(lambda q: jnp.stack(dyn_tip(dyn, q)))(jnp.array(q))])


def directions(R, seed=3):
    d = np.random.default_rng(seed).normal(size=(R, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def pinocchio_rollout(urdf, steps, F):
    """The reference: rollout_pinocchio_panda.py's loop, recording q after every step."""
    import pinocchio as pin
    full = pin.buildModelFromUrdf(urdf)
    model = pin.buildReducedModel(full, [full.getJointId(n) for n in full.names if "finger" in n],
                                  pin.neutral(full))
    data = model.createData()
    tip, link = model.getFrameId(sp.TIP), model.getFrameId(sp.FORCE_LINK)

    def jac(fid, q):
        return pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]

    def control(q, v, xd):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J = jac(tip, q)
        x = data.oMf[tip].translation
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        dJdq = pin.getFrameClassicalAcceleration(model, data, tip, pin.LOCAL_WORLD_ALIGNED).linear
        H = pin.crba(model, data, q)
        H = np.triu(H) + np.triu(H, 1).T
        h = pin.rnea(model, data, q, v, np.zeros(model.nv))
        Hi = np.linalg.inv(H)
        Jb = Hi @ J.T @ np.linalg.inv(J @ Hi @ J.T)
        N = np.eye(model.nv) - Jb @ J
        a = Jb @ (KP * (xd - x) - KV * (J @ v) - dJdq) + N @ (-KN * v)
        return H @ a + h

    def ext(q):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        return jac(link, q).T @ F

    def f(q, v, tau):
        return v, pin.aba(model, data, q, v, tau + ext(q))

    q, v = np.array(Q0), np.zeros(7)
    pin.framesForwardKinematics(model, data, q)
    xd = data.oMf[tip].translation.copy()
    qs = []
    dt = DT
    for _ in range(steps):
        tau = control(q, v, xd)
        k1 = f(q, v, tau)
        k2 = f(q + dt / 2 * k1[0], v + dt / 2 * k1[1], tau)
        k3 = f(q + dt / 2 * k2[0], v + dt / 2 * k2[1], tau)
        k4 = f(q + dt * k3[0], v + dt * k3[1], tau)
        q = q + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        v = v + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        qs.append(q)
    return np.array(qs), xd


def check(dyn, urdf, steps):
    F = np.array([0.0, PUSH, 0.0])
    ref, xd_ref = pinocchio_rollout(urdf, steps, F)
    xd = tip_np(dyn, Q0)
    fn = make_batch(dyn, steps, keep_q=True)
    out = fn(jnp.array(Q0), jnp.array(xd), jnp.array(F[None]))
    qs = np.asarray(out["qs"][0])
    d = np.abs(qs - ref)
    worst, end = float(d.max()), float(d[-1].max())
    print(f"[jax-panda] check: x_d differs from Pinocchio's by {np.abs(xd - xd_ref).max():.1e} m")
    print(f"[jax-panda] check: {steps} steps ({steps * DT:g} s), 30 N along +y on panda_link4: max |q_jax - q_pin| "
          f"{worst:.2e} rad over the run, {end:.2e} rad at the end (|q - q0| at the end "
          f"{np.abs(ref[-1] - np.array(Q0)).max():.3f} rad); tip error at the end {float(out['err'][0]):.2e} m")
    ok = np.isfinite(d).all() and worst <= 1e-9
    print(f"[jax-panda] check: {'ok' if ok else 'FAILED'} (tolerance 1e-9 rad)")
    return 0 if ok else 1


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rollouts", default="16,64")
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--urdf", default=URDF)
    ap.add_argument("--check", action="store_true")
    a = ap.parse_args()
    dyn = Dynamics(sp.Chain(a.urdf, sp.TIP, sp.FORCE_LINK, sp.FORCE_POINT))
    if a.check:
        sys.exit(check(dyn, a.urdf, a.steps))
    xd = jnp.array(tip_np(dyn, Q0))
    fn = make_batch(dyn, a.steps)
    for R in [int(x) for x in a.rollouts.split(",")]:
        forces = jnp.array(PUSH * directions(R))
        t0 = time.perf_counter()
        jax.block_until_ready(fn(jnp.array(Q0), xd, forces))
        comp = time.perf_counter() - t0
        ts = []
        for _ in range(a.reps):
            t0 = time.perf_counter()
            out = jax.block_until_ready(fn(jnp.array(Q0), xd, forces))
            ts.append(time.perf_counter() - t0)
        med = float(np.median(ts))
        err = np.asarray(out["err"])
        print(f"[jax-panda] R={R} steps={a.steps}: median {med:.3f} s over {a.reps} runs -> "
              f"{R * a.steps / med / 1e6:.4f} M rollout-steps/s (min {min(ts):.3f} s; first call with compilation "
              f"{comp:.1f} s); tip error at the end: median {np.median(err):.2e} m, max {err.max():.2e} m")


if __name__ == "__main__":
    main()
