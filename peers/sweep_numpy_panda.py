#!/usr/bin/env python3
"""Hand-vectorised numpy peer of `forcesweep bench sweep --arm panda`: the spatial measures of
shared/peers/sweep_pinocchio_panda.py (position task, tip = origin of panda_hand, force point = origin of
panda_link4: J, J_F, H by the composite rigid body algorithm, psi+ = sigma_max(J+^T J_F^T),
psi_bar = sigma_max(Jbar^T J_F^T), s = sigma_max(J H^-1 J_F^T)) over a batch of configurations at once.

What it times: configurations drawn uniformly within the URDF's joint limits (seeded), evaluated in chunks of
--chunk configurations; per chunk the three measures for every configuration. Prints one line per chunk size
('[numpy-panda] N configs in T s -> X M configs/s', the median of --reps runs) and the best. Single-threaded
numpy (no BLAS in the hot path: every operation is elementwise over the batch).

Run:  python sweep_numpy_panda.py [--n 200000] [--chunk 1024,4096,16384,65536] [--reps 3]
      python sweep_numpy_panda.py --check        # against Pinocchio on 200 configurations (pip install pin)
Needs numpy (and `pin` for --check). Reads ../robots/panda.urdf (--urdf to change it).

Structure of arrays: every quantity of every joint is an array over the batch (the batch is the last axis, and
quantities of all joints are stacked in front of it where the step is the same for each joint); Python loops run
only over joints (the forward-kinematics and composite-inertia recursions, the factorisation).

The chain (read from the URDF with xml.etree, the conventions of shared/spatial.md and of forcesweep): the moving
joints from the root link to the tip link, root first; fixed joints merged into their parent; joints off the
chain (the Panda's two finger joints) held at 0 and their links rigidly attached to the chain body they hang
from (their masses count in H); each <inertial> used in full (mass, centre of mass, tensor rotated by its
<origin rpy>); every revolute axis turned onto the z axis of its body frame by a constant rotation (so a joint's
motion is one rotation about z; for the Panda all axes are already z). Gravity plays no part in these measures.
Constant rotations are used as they are, except that entries below 1e-15 in magnitude (cos(pi/2) = 6.1e-17 in
the rpy of +-pi/2) are taken as 0 so that the products with them are skipped: a change below double rounding.

Per configuration (n = 7):
  forward kinematics: W_i = W_{i-1} C_i Rz(q_i) (C_i constant, applied as a sparse constant combination of
      columns), o_i = o_{i-1} + W_{i-1} t_i, z_i = third column of W_i.
  J columns z_i x (p_tip - o_i); the tip lies on joint 7's axis (panda_link8 is 0.107 m along it), so that
      column is exactly zero and is skipped (detected from the constants, not assumed).
  J_F columns z_i x (a - o_i) for the joints up to the force link, a = o_L + W_L p (= J_v - [R p]x J_w);
      joint 4's column is zero for a point on its axis (again detected), later joints do not move link 4.
  H by CRBA in world coordinates: per body the world inertia about the origin (W I W^T + m(|c|^2 1 - c c^T)),
      composites from the tip (reverse cumulative sums), the spatial force F_j = I^C_j S_j of each joint's
      motion S_j = (z_j, o_j x z_j), H_ij = S_i . F_j for i <= j.
  H = L^T L (L lower triangular: Featherstone's LTL factorisation, from the tip), so that U = L^-T J^T and
      V = L^-T J_F^T are solved from the last row up and keep the zero rows of J^T and J_F^T:
      A = J H^-1 J^T = U^T U, B = J H^-1 J_F^T = U^T V,
      s = sigma_max(B), psi_bar = sigma_max(A^-1 B), psi+ = sigma_max((J J^T)^-1 J J_F^T) (J^T (J J^T)^-1 = J+
      for full row rank; 3x3 inverses by the adjugate).
  sigma_max of a 3x3 M: sqrt of the largest eigenvalue of M M^T by the closed trigonometric form
      (lambda = q + 2 p cos(acos(r)/3)), which is well conditioned for the largest eigenvalue.
"""
import argparse
import math
import os
import sys
import time
import xml.etree.ElementTree as ET

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
URDF = os.path.join(HERE, "..", "robots", "panda.urdf")
TIP, FORCE_LINK, FORCE_POINT = "panda_hand", "panda_link4", (0.0, 0.0, 0.0)
SNAP = 1e-15


# ------------------------------------------------------------------ the chain from the URDF
def _floats(s, n=3):
    v = [float(x) for x in s.split()] if s else [0.0] * n
    if len(v) != n:
        raise ValueError(f"expected {n} numbers, got {s!r}")
    return np.array(v)


def rpy_matrix(rpy):
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _origin(el):
    o = el.find("origin")
    if o is None:
        return np.eye(3), np.zeros(3)
    return rpy_matrix(_floats(o.get("rpy"))), _floats(o.get("xyz"))


def _z_onto(axis):
    """A rotation A with A e_z = axis."""
    a = axis / np.linalg.norm(axis)
    z = np.array([0.0, 0.0, 1.0])
    v, c = np.cross(z, a), float(z @ a)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + k + k @ k / (1.0 + c)


class Chain:
    """The constants of a serial chain with every joint turned onto z: joint i (0-based) moves body i.
    C[i], t[i]: rotation and offset of joint i's frame in body i-1's frame (body -1 = the root = the world);
    mass[i], com[i], inertia[i] (about the COM): body i's rigid assembly in its frame;
    tip, force: (body, point in that body's frame); lower, upper: joint limits; names: joint names."""

    def __init__(self, urdf, tip, force_link, force_point):
        root_el = ET.parse(urdf).getroot()
        links = {l.get("name"): l for l in root_el.findall("link")}
        joints = {}
        for j in root_el.findall("joint"):
            R, p = _origin(j)
            ax = j.find("axis")
            joints[j.get("name")] = dict(type=j.get("type"), parent=j.find("parent").get("link"),
                                         child=j.find("child").get("link"), R=R, p=p,
                                         axis=_floats(ax.get("xyz")) if ax is not None else np.array([1.0, 0, 0]),
                                         limit=j.find("limit"))
        parent_joint = {j["child"]: n for n, j in joints.items()}
        roots = [l for l in links if l not in parent_joint]
        if len(roots) != 1:
            raise ValueError(f"{urdf}: expected one root link, found {roots}")
        for name in (tip, force_link):
            if name not in links:
                raise ValueError(f"{urdf}: no link {name!r}")
        # the chain: joints from the root to the tip
        path, l = [], tip
        while l in parent_joint:
            path.append(parent_joint[l])
            l = joints[parent_joint[l]]["parent"]
        path.reverse()
        moving = [n for n in path if joints[n]["type"] in ("revolute", "continuous")]
        for n in path:
            if joints[n]["type"] not in ("revolute", "continuous", "fixed"):
                raise ValueError(f"{urdf}: joint {n}: type {joints[n]['type']} on the chain is not supported here")
        body_of_joint = {n: i for i, n in enumerate(moving)}
        # every link: its body (-1 = the root) and its pose in that body's (URDF) frame, joints off the chain at 0
        place = {roots[0]: (-1, np.eye(3), np.zeros(3))}

        def placed(link):
            if link not in place:
                jn = parent_joint[link]
                j = joints[jn]
                if jn in body_of_joint:
                    place[link] = (body_of_joint[jn], np.eye(3), np.zeros(3))
                else:
                    b, R0, p0 = placed(j["parent"])
                    place[link] = (b, R0 @ j["R"], p0 + R0 @ j["p"])
            return place[link]

        for l in links:
            placed(l)
        n = len(moving)
        A = [_z_onto(joints[m]["axis"]) for m in moving]  # body frame' = body frame . A
        Aof = lambda b: np.eye(3) if b < 0 else A[b]  # noqa: E731
        self.C, self.t = [], []
        for i, m in enumerate(moving):
            j = joints[m]
            b, R0, p0 = placed(j["parent"])
            assert b == i - 1, f"joint {m}: its parent link hangs from body {b}, not {i - 1}"
            self.C.append(snap(Aof(b).T @ R0 @ j["R"] @ A[i]))
            self.t.append(snap(Aof(b).T @ (p0 + R0 @ j["p"])))
        self.mass, self.com, self.inertia = np.zeros(n), np.zeros((n, 3)), np.zeros((n, 3, 3))
        for b in range(n):
            parts = []
            for ln, (bb, R0, p0) in place.items():
                if bb != b:
                    continue
                inl = links[ln].find("inertial")
                if inl is None:
                    continue
                m = float(inl.find("mass").get("value"))
                Ri, pi = _origin(inl)
                e = inl.find("inertia")
                g = lambda k: float(e.get(k, "0"))  # noqa: E731
                Ic = np.array([[g("ixx"), g("ixy"), g("ixz")], [g("ixy"), g("iyy"), g("iyz")],
                               [g("ixz"), g("iyz"), g("izz")]])
                Rb = A[b].T @ R0 @ Ri
                parts.append((m, A[b].T @ (p0 + R0 @ pi), Rb @ Ic @ Rb.T))
            mt = sum(m for m, _, _ in parts)
            c = sum(m * c for m, c, _ in parts) / mt if mt > 0 else np.zeros(3)
            Ib = np.zeros((3, 3))
            for m, ci, Ici in parts:
                d = ci - c
                Ib += Ici + m * (d @ d * np.eye(3) - np.outer(d, d))
            self.mass[b], self.com[b], self.inertia[b] = mt, c, Ib
        bt, Rt, pt = placed(tip)
        bf, Rf, pf = placed(force_link)
        self.tip = (bt, Aof(bt).T @ pt)
        self.force = (bf, Aof(bf).T @ (pf + Rf @ np.asarray(force_point, float)))
        lim = [joints[m]["limit"] for m in moving]
        self.lower = np.array([float(x.get("lower")) if x is not None and joints[m]["type"] == "revolute"
                               else -math.pi for x, m in zip(lim, moving)])
        self.upper = np.array([float(x.get("upper")) if x is not None and joints[m]["type"] == "revolute"
                               else math.pi for x, m in zip(lim, moving)])
        self.names = moving
        self.n = n


def snap(M):
    M = np.array(M, float)
    M[np.abs(M) < SNAP] = 0.0
    return M


# ------------------------------------------------------------------ the vectorised measures
def lincomb(cols, coef):
    """sum_k coef[k] * cols[k] with the zero coefficients skipped and +-1 taken without a multiplication."""
    out = None
    for c, v in zip(coef, cols):
        if c == 0.0:
            continue
        if out is None:
            out = v if c == 1.0 else (-v if c == -1.0 else c * v)
        elif c == 1.0:
            out = out + v
        elif c == -1.0:
            out = out - v
        else:
            out = out + c * v
    return out if out is not None else np.zeros_like(cols[0])


def cross(a, b):
    """a x b over the first axis of length 3 (any trailing batch shape)."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def sym_lmax(a00, a01, a02, a11, a12, a22):
    """Largest eigenvalue of the symmetric 3x3 [[a00 a01 a02] [. a11 a12] [. . a22]] (trigonometric form)."""
    q = (a00 + a11 + a22) * (1.0 / 3.0)
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    off = a01 * a01 + a02 * a02 + a12 * a12
    p2 = (b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * off) * (1.0 / 6.0)
    p2 = np.maximum(p2, 1e-300)
    p = np.sqrt(p2)
    det = b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02) + a02 * (a01 * a12 - b11 * a02)
    r = np.clip(det / (2.0 * p2 * p), -1.0, 1.0)
    return q + 2.0 * p * np.cos(np.arccos(r) * (1.0 / 3.0))


def smax3(M):
    """sigma_max of the 3x3 M given as M[a][b] arrays."""
    g = [[M[a][0] * M[b][0] + M[a][1] * M[b][1] + M[a][2] * M[b][2] for b in range(3)] for a in range(3)]
    return np.sqrt(sym_lmax(g[0][0], g[0][1], g[0][2], g[1][1], g[1][2], g[2][2]))


def inv3_mul(G, K):
    """G^-1 K for symmetric G (adjugate / determinant), 3x3 each as [a][b] arrays."""
    c00 = G[1][1] * G[2][2] - G[1][2] * G[1][2]
    c01 = G[0][2] * G[1][2] - G[0][1] * G[2][2]
    c02 = G[0][1] * G[1][2] - G[0][2] * G[1][1]
    c11 = G[0][0] * G[2][2] - G[0][2] * G[0][2]
    c12 = G[0][1] * G[0][2] - G[0][0] * G[1][2]
    c22 = G[0][0] * G[1][1] - G[0][1] * G[0][1]
    rd = 1.0 / (G[0][0] * c00 + G[0][1] * c01 + G[0][2] * c02)
    adj = [[c00, c01, c02], [c01, c11, c12], [c02, c12, c22]]
    return [[(adj[a][0] * K[0][b] + adj[a][1] * K[1][b] + adj[a][2] * K[2][b]) * rd for b in range(3)]
            for a in range(3)]


class Kernel:
    def __init__(self, ch):
        self.ch = ch
        n = ch.n
        bt, pt = ch.tip
        bf, pf = ch.force
        # structurally zero Jacobian columns: joints after the point's body, and joints whose axis passes
        # through the point at every configuration (the point fixed in the joint's own body, on its z axis)
        self.jcols = [i for i in range(bt + 1) if not (i == bt and abs(pt[0]) == 0.0 and abs(pt[1]) == 0.0)]
        self.fcols = [i for i in range(bf + 1) if not (i == bf and abs(pf[0]) == 0.0 and abs(pf[1]) == 0.0)]
        self.n = n

    def measures(self, q):
        """q: (n, N) -> psi_pinv, psi_bar, s, each (N,)."""
        ch, n = self.ch, self.n
        c, s = np.cos(q), np.sin(q)
        e = [np.array([[1.0], [0.0], [0.0]]), np.array([[0.0], [1.0], [0.0]]), np.array([[0.0], [0.0], [1.0]])]
        W, o = e, np.zeros((3, 1))
        Ws, Os = [], []
        for i in range(n):
            C, t = ch.C[i], ch.t[i]
            o = o + lincomb(W, t)
            P = [lincomb(W, C[:, k]) for k in range(3)]
            W = [c[i] * P[0] + s[i] * P[1], c[i] * P[1] - s[i] * P[0], P[2]]
            if W[2].shape[1] != q.shape[1]:
                W[2] = np.broadcast_to(W[2], (3, q.shape[1]))
            if o.shape[1] != q.shape[1]:
                o = np.broadcast_to(o, (3, q.shape[1]))
            Ws.append(W)
            Os.append(o)
        Z = np.stack([w[2] for w in Ws])  # (n,3,N)
        O = np.stack(Os)
        bt, pt = ch.tip
        bf, pf = ch.force
        ptip = Os[bt] + lincomb(Ws[bt], pt)
        pfor = Os[bf] + lincomb(Ws[bf], pf)
        jc, fc = self.jcols, self.fcols
        zero = np.zeros(q.shape[1])
        Jc = cross(np.moveaxis(Z[jc], 1, 0), np.moveaxis(ptip[None] - O[jc], 1, 0))  # (3, |jc|, N)
        Fc = cross(np.moveaxis(Z[fc], 1, 0), np.moveaxis(pfor[None] - O[fc], 1, 0))
        J = [[zero] * n for _ in range(3)]
        JF = [[zero] * n for _ in range(3)]
        for a in range(3):
            for k, i in enumerate(jc):
                J[a][i] = Jc[a, k]
            for k, i in enumerate(fc):
                JF[a][i] = Fc[a, k]
        H = self.inertia(Ws, Os, Z, O)
        L = ltl(H, n)
        U = [ltl_solve(L, [J[a][i] for i in range(n)], n, jc) for a in range(3)]
        V = [ltl_solve(L, [JF[a][i] for i in range(n)], n, fc) for a in range(3)]
        rows = range(n)
        A = [[sum_(U[a][i] * U[b][i] for i in rows if U[a][i] is not None and U[b][i] is not None)
              for b in range(3)] for a in range(3)]
        B = [[sum_(U[a][i] * V[b][i] for i in rows if U[a][i] is not None and V[b][i] is not None)
              for b in range(3)] for a in range(3)]
        s_ = smax3(B)
        psi_bar = smax3(inv3_mul(A, B))
        G = [[sum_(J[a][i] * J[b][i] for i in jc) for b in range(3)] for a in range(3)]
        K = [[sum_(J[a][i] * JF[b][i] for i in fc if i in jc) for b in range(3)] for a in range(3)]
        psi_p = smax3(inv3_mul(G, K))
        return psi_p, psi_bar, s_

    def inertia(self, Ws, Os, Z, O):
        ch, n = self.ch, self.n
        Ms = np.cumsum(ch.mass[::-1])[::-1]
        hs, Is = [], []
        for k in range(n):
            W, o = Ws[k], Os[k]
            cw = o + lincomb(W, ch.com[k])
            Ib = ch.inertia[k]
            T = [lincomb(W, Ib[:, cidx]) for cidx in range(3)]  # columns of W Ib
            # I = T W^T: I[a][d] = sum_c T_c[a] W_c[d]
            m = ch.mass[k]
            cc = cw[0] * cw[0] + cw[1] * cw[1] + cw[2] * cw[2]
            Iw = {}
            for a, d in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)):
                v = T[0][a] * W[0][d] + T[1][a] * W[1][d] + T[2][a] * W[2][d] - m * cw[a] * cw[d]
                if a == d:
                    v = v + m * cc
                Iw[a, d] = v
            hs.append(m * cw)
            Is.append(np.stack([Iw[0, 0], Iw[0, 1], Iw[0, 2], Iw[1, 1], Iw[1, 2], Iw[2, 2]]))
        h = np.cumsum(np.stack(hs)[::-1], 0)[::-1]  # (n,3,N)
        I6 = np.cumsum(np.stack(Is)[::-1], 0)[::-1]  # (n,6,N)
        Zt, Ht = np.moveaxis(Z, 1, 0), np.moveaxis(h, 1, 0)  # (3,n,N)
        v = cross(np.moveaxis(O, 1, 0), Zt)  # o x z
        f = Ms[None, :, None] * v + cross(Zt, Ht)
        I00, I01, I02, I11, I12, I22 = [I6[:, k] for k in range(6)]
        nn = np.stack([I00 * Zt[0] + I01 * Zt[1] + I02 * Zt[2],
                       I01 * Zt[0] + I11 * Zt[1] + I12 * Zt[2],
                       I02 * Zt[0] + I12 * Zt[1] + I22 * Zt[2]]) + cross(Ht, v)
        S = np.concatenate([Zt, v])  # (6,n,N)
        F = np.concatenate([nn, f])
        H = [[None] * n for _ in range(n)]
        for j in range(n):
            Hj = (S[:, :j + 1] * F[:, j:j + 1]).sum(0)  # (j+1, N)
            for i in range(j + 1):
                H[i][j] = H[j][i] = Hj[i]
        return H


def sum_(it):
    out = None
    for x in it:
        out = x if out is None else out + x
    return out


def ltl(H, n):
    """H = L^T L, L lower triangular (Featherstone's LTL: from the last joint up). Returns L with 1/L_kk."""
    A = [row[:] for row in H]
    L = [[None] * n for _ in range(n)]
    for k in range(n - 1, -1, -1):
        d = np.sqrt(A[k][k])
        rd = 1.0 / d
        L[k][k] = (d, rd)
        for i in range(k):
            L[k][i] = A[k][i] * rd
        for i in range(k):
            for j in range(i + 1):
                A[i][j] = A[i][j] - L[k][i] * L[k][j]
                A[j][i] = A[i][j]
    return L


def ltl_solve(L, b, n, nz):
    """x = L^-T b (L^T upper: from the last row up); rows of b outside nz are zero, and stay None in x until
    a nonzero row above them... (the zero rows below the first nonzero one stay zero)."""
    x = [None] * n
    started = False
    for k in range(n - 1, -1, -1):
        # row k of L^T x = b: L_kk x_k + sum_{i>k} L_ik x_i = b_k
        acc = b[k] if k in nz else None
        for i in range(k + 1, n):
            if x[i] is not None:
                t = L[i][k] * x[i]
                acc = -t if acc is None else acc - t
        if acc is not None:
            x[k] = acc * L[k][k][1]
            started = True
    del started
    return x


# ------------------------------------------------------------------ driver
def pinocchio_measures(urdf, qs):
    """The reference: Pinocchio per configuration, exactly as shared/peers/sweep_pinocchio_panda.py."""
    import pinocchio as pin
    full = pin.buildModelFromUrdf(urdf)
    model = pin.buildReducedModel(full, [full.getJointId(n) for n in full.names if "finger" in n],
                                  pin.neutral(full))
    data = model.createData()
    tip, link = model.getFrameId(TIP), model.getFrameId(FORCE_LINK)
    p = np.array(FORCE_POINT)
    out = []
    for q in qs:
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J = pin.getFrameJacobian(model, data, tip, pin.LOCAL_WORLD_ALIGNED)[:3]
        Jl = pin.getFrameJacobian(model, data, link, pin.LOCAL_WORLD_ALIGNED)
        r = data.oMf[link].rotation @ p
        S = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
        JF = Jl[:3] - S @ Jl[3:]
        H = pin.crba(model, data, q)
        H = np.triu(H) + np.triu(H, 1).T
        HiJt = np.linalg.solve(H, np.hstack([J.T, JF.T]))
        X, Y = HiJt[:, :3], HiJt[:, 3:]
        s = np.linalg.norm(J @ Y, 2)
        Jb = X @ np.linalg.inv(J @ X)
        psi_p = np.linalg.norm(np.linalg.pinv(J).T @ JF.T, 2)
        psi_b = np.linalg.norm(Jb.T @ JF.T, 2)
        out.append((psi_p, psi_b, s))
    return np.array(out).T, (model.lowerPositionLimit, model.upperPositionLimit)


def configs(ch, n, seed=1):
    return np.random.default_rng(seed).uniform(ch.lower, ch.upper, (n, ch.n))


def run(kern, qT, chunk):
    N = qT.shape[1]
    out = np.empty((3, N))
    for a in range(0, N, chunk):
        r = kern.measures(qT[:, a:a + chunk])
        for k in range(3):
            out[k, a:a + chunk] = r[k]
    return out


def check(kern, ch, urdf, n):
    qs = configs(ch, n, seed=7)
    ref, (lo, hi) = pinocchio_measures(urdf, qs)
    if not (np.allclose(lo, ch.lower, rtol=0, atol=0) and np.allclose(hi, ch.upper, rtol=0, atol=0)):
        print(f"[numpy-panda] check: joint limits differ from Pinocchio's: {ch.lower} {ch.upper} vs {lo} {hi}")
        return 1
    got = np.array(run(kern, np.ascontiguousarray(qs.T), 64))
    rel = np.abs(got - ref) / np.abs(ref)
    worst = 0.0
    for k, name in enumerate(("psi+", "psi_bar", "s")):
        i = int(np.argmax(rel[k]))
        print(f"[numpy-panda] check {name:7s}: max relative error {rel[k, i]:.2e} over {n} configurations "
              f"(at #{i}: {got[k, i]:.12g} vs Pinocchio {ref[k, i]:.12g})")
        worst = max(worst, float(rel[k].max()))
    ok = np.isfinite(rel).all() and worst <= 1e-9
    print(f"[numpy-panda] check: max relative error {worst:.2e} ({'ok' if ok else 'FAILED'}, tolerance 1e-9)")
    return 0 if ok else 1


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=200_000)
    ap.add_argument("--chunk", default="1024,4096,16384,65536")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--urdf", default=URDF)
    ap.add_argument("--check", action="store_true")
    a = ap.parse_args()
    ch = Chain(a.urdf, TIP, FORCE_LINK, FORCE_POINT)
    kern = Kernel(ch)
    if a.check:
        sys.exit(check(kern, ch, a.urdf, 200))
    qT = np.ascontiguousarray(configs(ch, a.n).T)
    best = None
    for chunk in [int(x) for x in a.chunk.split(",")]:
        run(kern, qT[:, :min(a.n, 2 * chunk)], chunk)  # warm-up
        ts = []
        for _ in range(a.reps):
            t0 = time.perf_counter()
            run(kern, qT, chunk)
            ts.append(time.perf_counter() - t0)
        med = float(np.median(ts))
        rate = a.n / med / 1e6
        print(f"[numpy-panda] chunk={chunk:6d}: {a.n} configs in {med:.3f} s -> {rate:.3f} M configs/s "
              f"(median of {a.reps}; min {min(ts):.3f} s)")
        if best is None or rate > best[1]:
            best = (chunk, rate, med)
    print(f"[numpy-panda] best: chunk={best[0]}: {a.n} configs in {best[2]:.3f} s -> {best[1]:.3f} M configs/s")


if __name__ == "__main__":
    main()
