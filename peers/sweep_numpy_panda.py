#!/usr/bin/env python3
"""Hand-vectorised numpy peer of `forcesweep bench sweep --arm panda`: the spatial measures of
the project's Pinocchio peer sweep_pinocchio_panda.py (position task, tip = origin of panda_hand, force point = origin of
panda_link4: J, J_F, H by the composite rigid body algorithm, psi+ = sigma_max(J+^T J_F^T),
psi_bar = sigma_max(Jbar^T J_F^T), s = sigma_max(J H^-1 J_F^T)) over a batch of configurations at once.

What it times: configurations drawn uniformly within the URDF's joint limits (seeded), evaluated in chunks of
--chunk configurations; per chunk the three measures for every configuration (the cosines and sines of the
joint angles included, the drawing of the configurations not). Prints one line per chunk size
('[numpy-panda] chunk=C: N configs in T s -> X M configs/s', the median of --reps runs) and the best. One
thread: every operation is a numpy ufunc over the batch (no BLAS, no np.linalg in the hot path).

Run:  python sweep_numpy_panda.py [--n 200000] [--chunk 1024,4096,16384,65536] [--reps 3]
      python sweep_numpy_panda.py --check        # against Pinocchio on 200 configurations (pip install pin)
      python sweep_numpy_panda.py --eager        # the same kernel run directly on arrays (slower: see below)
      python sweep_numpy_panda.py --dump prog.py # write the generated straight-line program
Needs numpy (and `pin` for --check). Reads ../robots/panda.urdf (--urdf to change it).
--check evaluates 200 seeded configurations here and with Pinocchio exactly as sweep_pinocchio_panda.py does
(crba, getFrameJacobian LOCAL_WORLD_ALIGNED, np.linalg.solve / inv / pinv / 2-norm), prints the largest relative
difference of each measure and exits 1 if any exceeds 1e-9.

Structure of arrays: every scalar of every joint (each entry of a rotation, a Jacobian column, H, its factor)
is one array over the batch; Python loops run only over joints (the kinematic and composite-inertia recursions,
the factorisation, the solves). The kernel is written once, in that scalar style, over the chain's constants
(products with a constant 0 skipped, a constant +-1 taken as a sign: the Panda's joint rotations are signed
permutations, so most of W_{i-1} C_i costs nothing). Run directly on arrays (--eager) most of its time is
Python deciding those folds; so it is run once on symbols instead and recorded as one straight-line function of
about 1460 numpy ufunc calls with out= buffers (common subexpressions merged, dead values dropped, negations
folded into the additions and products that use them, a buffer reused as soon as its value is dead so that the
working set stays in cache): the same arithmetic, done by numpy, without the interpreter overhead. Recording
takes about 0.04 s once, before the timing (like a jit's compilation).

The chain (read from the URDF with xml.etree, the conventions of docs/math.md and of forcesweep): the moving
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
  H by CRBA in the body frames (Featherstone ch. 6): composite inertias (m, h = m c, I about the frame origin)
      from the tip, each carried into its parent's frame by Rz(q) (double-angle form), the constant C_i and the
      shift t_i; then each joint's spatial force F_j = I^C_j e_z carried down the chain, H_ij = (F_j in frame i)
      . e_z for i <= j.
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
# Every scalar of the computation is either a Python float (a constant of the chain, folded at trace time:
# products with 0 skipped, factors +-1 taken as signs) or an ndarray over the batch.
def _c(x):
    return type(x) is float


def lin(terms):
    """sum of sign * a * b over the terms (sign +1 or -1; a, b constants or batch arrays), constants folded;
    the accumulator is updated in place once it is an array of its own."""
    const = 0.0
    pos, neg = [], []
    for sg, a, b in terms:
        if _c(a) and _c(b):
            const += sg * a * b
            continue
        if _c(b):
            a, b = b, a
        if _c(a):
            if a == 0.0:
                continue
            if a < 0.0:
                sg, a = -sg, -a
        (pos if sg > 0 else neg).append((a, b))
    acc, own = None, False
    for k, (a, b) in enumerate(pos + neg):
        minus = k >= len(pos)
        if _c(a) and a == 1.0:
            v, fresh = b, False
        else:
            v, fresh = a * b, True
        if acc is None:
            if minus:
                acc, own = -v, True
            else:
                acc, own = v, fresh
        elif own:
            if minus:
                acc -= v
            else:
                acc += v
        elif fresh and not minus:
            v += acc
            acc, own = v, True
        else:
            acc, own = (acc - v if minus else acc + v), True
    if acc is None:
        return const
    if const != 0.0:
        if own:
            acc += const
        else:
            acc = acc + const
    return acc


def mul(a, b):
    return lin([(1, a, b)])


def dot(u, v):
    return lin([(1, a, b) for a, b in zip(u, v)])


def cross(a, b):
    return [lin([(1, a[1], b[2]), (-1, a[2], b[1])]), lin([(1, a[2], b[0]), (-1, a[0], b[2])]),
            lin([(1, a[0], b[1]), (-1, a[1], b[0])])]


def sub3(a, b):
    return [lin([(1, 1.0, x), (-1, 1.0, y)]) for x, y in zip(a, b)]


SYM = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]  # the six entries of a symmetric 3x3, in this order
SIDX = {(a, b): k for k, (a, b) in enumerate(SYM)}
SIDX.update({(b, a): k for (a, b), k in list(SIDX.items())})


def sym6(M):
    return [float(M[a, b]) for a, b in SYM]


def rot6(C):
    """The 6x6 constant map of the symmetric entries under I -> C I C^T."""
    K = np.zeros((6, 6))
    for p, (a, b) in enumerate(SYM):
        for c in range(3):
            for d in range(3):
                K[p, SIDX[c, d]] += C[a, c] * C[b, d]
    return snap(K)


def sym_lmax(a00, a01, a02, a11, a12, a22):
    """Largest eigenvalue of the symmetric 3x3 [[a00 a01 a02] [. a11 a12] [. . a22]] by the trigonometric form
    lambda = q + 2 p cos(acos(r) / 3)."""
    q = (a00 + a11 + a22) * (1.0 / 3.0)
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p2 = lin([(1, b00, b00), (1, b11, b11), (1, b22, b22), (1, 2.0 * a01, a01), (1, 2.0 * a02, a02),
              (1, 2.0 * a12, a12)])
    p2 = np.maximum(p2 * (1.0 / 6.0), 1e-300)
    p = np.sqrt(p2)
    det = lin([(1, b00, lin([(1, b11, b22), (-1, a12, a12)])), (-1, a01, lin([(1, a01, b22), (-1, a12, a02)])),
               (1, a02, lin([(1, a01, a12), (-1, b11, a02)]))])
    r = np.minimum(np.maximum(det / (2.0 * p2 * p), -1.0), 1.0)
    return q + 2.0 * p * np.cos(np.arccos(r) * (1.0 / 3.0))


def smax3(M, scale=None):
    """sigma_max of the 3x3 M (rows of scalars), times |scale| if given."""
    g = {(a, b): dot(M[a], M[b]) for a, b in SYM}
    lm = sym_lmax(*[g[k] for k in SYM])
    out = np.sqrt(lm)
    return out if scale is None else out * np.abs(scale)


def adj_mul(G, K):
    """(adj(G) K, 1 / det G) for the symmetric 3x3 G, so that G^-1 K = adj(G) K / det G."""
    g = lambda a, b: G[SIDX[a, b]]  # noqa: E731
    c = {(0, 0): lin([(1, g(1, 1), g(2, 2)), (-1, g(1, 2), g(1, 2))]),
         (0, 1): lin([(1, g(0, 2), g(1, 2)), (-1, g(0, 1), g(2, 2))]),
         (0, 2): lin([(1, g(0, 1), g(1, 2)), (-1, g(0, 2), g(1, 1))]),
         (1, 1): lin([(1, g(0, 0), g(2, 2)), (-1, g(0, 2), g(0, 2))]),
         (1, 2): lin([(1, g(0, 1), g(0, 2)), (-1, g(0, 0), g(1, 2))]),
         (2, 2): lin([(1, g(0, 0), g(1, 1)), (-1, g(0, 1), g(0, 1))])}
    adj = lambda a, b: c[(a, b) if a <= b else (b, a)]  # noqa: E731
    det = lin([(1, g(0, 0), c[0, 0]), (1, g(0, 1), c[0, 1]), (1, g(0, 2), c[0, 2])])
    P = [[lin([(1, adj(a, k), K[k][b]) for k in range(3)]) for b in range(3)] for a in range(3)]
    return P, 1.0 / det


class Kernel:
    """The measures over a batch, written once for the chain's constants (see the module docstring)."""

    def __init__(self, ch):
        self.ch = ch
        self.n = n = ch.n
        bt, pt = ch.tip
        bf, pf = ch.force
        # structurally zero Jacobian columns: joints after the point's body, and the joint of the point's own
        # body when the point lies on that joint's axis (x = y = 0 in the body frame, whose z is the axis)
        self.jcols = [i for i in range(bt + 1) if not (i == bt and pt[0] == 0.0 and pt[1] == 0.0)]
        self.fcols = [i for i in range(bf + 1) if not (i == bf and pf[0] == 0.0 and pf[1] == 0.0)]
        self.C = [[[float(x) for x in row] for row in C] for C in ch.C]
        self.t = [[float(x) for x in t] for t in ch.t]
        self.K6 = [[[float(x) for x in row] for row in rot6(np.array(C))] for C in ch.C]
        self.m = [float(x) for x in ch.mass]
        self.hb = [[float(x) for x in ch.mass[k] * ch.com[k]] for k in range(n)]
        self.Ib = []
        for k in range(n):
            c = ch.com[k]
            self.Ib.append(sym6(snap(ch.inertia[k] + ch.mass[k] * (c @ c * np.eye(3) - np.outer(c, c)))))
        self.pt = [float(x) for x in pt]
        self.pf = [float(x) for x in pf]

    # -------------------------------------------------------------- forward kinematics (world frame)
    def kinematics(self, cq, sq):
        n = self.n
        W = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]  # W[col][row] of the previous body
        o = [0.0, 0.0, 0.0]
        frames = []
        for i in range(n):
            C, t = self.C[i], self.t[i]
            Wp = W
            o = [lin([(1, 1.0, o[r])] + [(1, t[b], Wp[b][r]) for b in range(3) if t[b] != 0.0]) for r in range(3)]
            P = [[lin([(1, C[b][k], Wp[b][r]) for b in range(3) if C[b][k] != 0.0]) for r in range(3)]
                 for k in range(3)]
            frames.append((P, o, cq[i], sq[i]))
            W = _Cols(P, cq[i], sq[i])
        return frames

    def point(self, frames, body, p):
        P, o, c, s = frames[body]
        W = _Cols(P, c, s)
        return [lin([(1, 1.0, o[r])] + [(1, p[b], W[b][r]) for b in range(3) if p[b] != 0.0]) for r in range(3)]

    def jac(self, frames, x, cols):
        J = [[0.0] * self.n for _ in range(3)]
        for i in cols:
            P, o, _, _ = frames[i]
            col = cross(P[2], sub3(x, o))
            for a in range(3):
                J[a][i] = col[a]
        return J

    # -------------------------------------------------------------- H by CRBA in the body frames
    def to_parent_inertia(self, m, h, I, k, trig):
        """The composite (m, h = m c, I about the origin) of body k's frame, in body k-1's frame, plus body
        k-1's own; also returns the intermediate rotated composite for the force pass."""
        c, s, hc2, hs2, c2, s2 = trig
        h1 = [lin([(1, c, h[0]), (-1, s, h[1])]), lin([(1, s, h[0]), (1, c, h[1])]), h[2]]
        xx, xy, xz, yy, yz, zz = I
        a2 = lin([(1, 1.0, xx), (1, 1.0, yy)])
        d2 = lin([(1, 1.0, xx), (-1, 1.0, yy)])
        r = lin([(1, d2, hc2), (-1, xy, s2)])
        ha = mul(0.5, a2)
        I1 = [lin([(1, 1.0, ha), (1, 1.0, r)]), lin([(1, d2, hs2), (1, xy, c2)]),
              lin([(1, c, xz), (-1, s, yz)]), lin([(1, 1.0, ha), (-1, 1.0, r)]),
              lin([(1, s, xz), (1, c, yz)]), zz]
        C, K6, t = self.C[k], self.K6[k], self.t[k]
        h2 = [lin([(1, C[a][b], h1[b]) for b in range(3)]) for a in range(3)]
        I2 = [lin([(1, K6[p][q], I1[q]) for q in range(6)]) for p in range(6)]
        # shift to the parent's origin (the child's origin is at t) and add the parent body
        ht2 = lin([(1, 2.0 * t[a], h2[a]) for a in range(3)])
        mt2 = m * sum(x * x for x in t)
        Ib, hb = self.Ib[k - 1], self.hb[k - 1]
        I3 = []
        for p, (a, b) in enumerate(SYM):
            terms = [(1, 1.0, I2[p]), (-1, t[b], h2[a]), (-1, t[a], h2[b]), (1, 1.0, Ib[p] - m * t[a] * t[b])]
            if a == b:
                terms += [(1, 1.0, ht2), (1, 1.0, mt2)]
            I3.append(lin(terms))
        h3 = [lin([(1, 1.0, h2[a]), (1, 1.0, m * t[a] + hb[a])]) for a in range(3)]
        return h3, I3

    def to_parent_force(self, nv, fv, k, z_only):
        """The spatial force (n about the origin, f) of body k's frame in body k-1's frame (z of n only)."""
        c, s = self.cq[k], self.sq[k]
        C, t = self.C[k], self.t[k]
        memo = {}

        def rz(v, key, b):
            if (key, b) not in memo:
                memo[key, b] = (lin([(1, c, v[0]), (-1, s, v[1])]) if b == 0 else
                                lin([(1, s, v[0]), (1, c, v[1])]) if b == 1 else v[2])
            return memo[key, b]

        def cv(v, key, a):
            if ("C" + key, a) not in memo:
                memo["C" + key, a] = lin([(1, C[a][b], rz(v, key, b)) for b in range(3) if C[a][b] != 0.0])
            return memo["C" + key, a]

        f2 = lambda a: cv(fv, "f", a)  # noqa: E731
        n2 = lambda a: cv(nv, "n", a)  # noqa: E731
        tf = [lambda: lin([(1, t[1], f2(2)), (-1, t[2], f2(1))] if t[1] or t[2] else []),
              lambda: lin([(1, t[2], f2(0)), (-1, t[0], f2(2))] if t[2] or t[0] else []),
              lambda: lin([(1, t[0], f2(1)), (-1, t[1], f2(0))] if t[0] or t[1] else [])]
        if z_only:
            return lin([(1, 1.0, n2(2)), (1, 1.0, tf[2]())])
        n3 = [lin([(1, 1.0, n2(a)), (1, 1.0, tf[a]())]) for a in range(3)]
        return n3, [f2(a) for a in range(3)]

    def inertia(self, cq, sq):
        n = self.n
        self.cq, self.sq = cq, sq
        m = self.m[n - 1]
        h, I = self.hb[n - 1], self.Ib[n - 1]
        comp = [None] * n
        comp[n - 1] = (h, I)
        for k in range(n - 1, 0, -1):
            c, s = cq[k], sq[k]
            hs2 = c * s
            s2 = hs2 + hs2
            c2 = lin([(1, c, c), (-1, s, s)])
            trig = (c, s, mul(0.5, c2), hs2, c2, s2)
            h, I = self.to_parent_inertia(m, h, I, k, trig)
            m = m + self.m[k - 1]
            comp[k - 1] = (h, I)
        H = [[None] * n for _ in range(n)]
        for j in range(n):
            h, I = comp[j]
            H[j][j] = I[5]
            nv = [I[2], I[4], I[5]]  # I e_z
            fv = [lin([(-1, 1.0, h[1])]), h[0], 0.0]  # e_z x h
            for i in range(j - 1, -1, -1):
                if i == 0:
                    H[0][j] = self.to_parent_force(nv, fv, 1, True)
                else:
                    nv, fv = self.to_parent_force(nv, fv, i + 1, False)
                    H[i][j] = nv[2]
                H[j][i] = H[i][j]
        return H

    # -------------------------------------------------------------- the measures
    def measures(self, q):
        """q: (n, N) -> psi_pinv, psi_bar, s, each (N,) (eagerly, on arrays)."""
        cq, sq = np.cos(q), np.sin(q)
        return self.measures_cs(list(cq), list(sq))

    def measures_cs(self, cq, sq):
        """The same from the cosines and sines of the joint angles (arrays or symbols)."""
        n = self.n
        frames = self.kinematics(cq, sq)
        bt, _ = self.ch.tip
        bf, _ = self.ch.force
        xt = self.point(frames, bt, self.pt)
        xf = self.point(frames, bf, self.pf)
        J = self.jac(frames, xt, self.jcols)
        JF = self.jac(frames, xf, self.fcols)
        H = self.inertia(cq, sq)
        L = ltl(H, n)
        U = [ltl_solve(L, J[a], n) for a in range(3)]
        V = [ltl_solve(L, JF[a], n) for a in range(3)]
        A = [dot(U[a], U[b]) for a, b in SYM]
        B = [[dot(U[a], V[b]) for b in range(3)] for a in range(3)]
        s_ = smax3(B)
        P, rd = adj_mul(A, B)
        psi_bar = smax3(P, rd)
        G = [dot(J[a], J[b]) for a, b in SYM]
        Kf = [[dot(J[a], JF[b]) for b in range(3)] for a in range(3)]
        P, rd = adj_mul(G, Kf)
        psi_p = smax3(P, rd)
        return psi_p, psi_bar, s_


class _Cols:
    """The columns of W = P Rz(q) of a body, computed when first asked for: W[col][row]."""

    def __init__(self, P, c, s):
        self.P, self.c, self.s, self.memo = P, c, s, {}

    def __getitem__(self, k):
        if k not in self.memo:
            P, c, s = self.P, self.c, self.s
            if k == 0:
                self.memo[k] = [lin([(1, c, P[0][r]), (1, s, P[1][r])]) for r in range(3)]
            elif k == 1:
                self.memo[k] = [lin([(1, c, P[1][r]), (-1, s, P[0][r])]) for r in range(3)]
            else:
                self.memo[k] = P[2]
        return self.memo[k]


def ltl(H, n, sqrt=np.sqrt):
    """H = L^T L with L lower triangular (Featherstone's LTL factorisation, from the last joint up).
    Returns L with (L_kk, 1/L_kk) on the diagonal."""
    A = [row[:] for row in H]
    L = [[None] * n for _ in range(n)]
    for k in range(n - 1, -1, -1):
        d = sqrt(A[k][k])
        rd = 1.0 / d
        L[k][k] = (d, rd)
        for i in range(k):
            L[k][i] = mul(A[k][i], rd)
        for i in range(k):
            for j in range(i + 1):
                A[i][j] = lin([(1, 1.0, A[i][j]), (-1, L[k][i], L[k][j])])
                A[j][i] = A[i][j]
    return L


def ltl_solve(L, b, n):
    """x = L^-T b (L^T is upper triangular: from the last row up). Zero rows of b at the bottom stay zero."""
    x = [0.0] * n
    for k in range(n - 1, -1, -1):
        acc = lin([(1, 1.0, b[k])] + [(-1, L[i][k], x[i]) for i in range(k + 1, n)])
        x[k] = mul(acc, L[k][k][1])
    return x


def ltl_solve_lower(L, b, n):
    """x = L^-1 b (L lower triangular: from the first row down)."""
    x = [0.0] * n
    for k in range(n):
        acc = lin([(1, 1.0, b[k])] + [(-1, L[k][i], x[i]) for i in range(k)])
        x[k] = mul(acc, L[k][k][1])
    return x


# ------------------------------------------------------------------ the straight-line program
# The kernel above runs as it stands on arrays (--eager), but most of its time is then Python deciding what to
# fold. So it is run once on symbols instead: every numpy operation it would do on a batch array is recorded
# (SSA form, common subexpressions merged, dead values dropped), and the recording is written out as one
# straight-line Python function of numpy ufunc calls with out= buffers, a buffer reused as soon as its value is
# dead (the working set then stays in cache). The arithmetic is exactly the eager one, operation for
# operation; `--dump FILE` writes the generated function.
_COMMUTE = {"add", "multiply", "maximum", "minimum"}


class Sym:
    """A batch array in the recording: an SSA value id, possibly negated (a negation is carried as a sign and
    folded into the additions, subtractions, products and quotients that use it; it costs an operation only
    where a value is needed as it is, by sqrt, cos, ... or as an output)."""
    __slots__ = ("tape", "id", "neg")
    __array_priority__ = 1000

    def __init__(self, tape, i, neg=False):
        self.tape, self.id, self.neg = tape, i, neg

    def _op(self, name, *args):
        return self.tape.op(name, args)

    def __add__(self, o): return self._op("add", self, o)
    def __radd__(self, o): return self._op("add", o, self)
    def __sub__(self, o): return self._op("subtract", self, o)
    def __rsub__(self, o): return self._op("subtract", o, self)
    def __mul__(self, o): return self._op("multiply", self, o)
    def __rmul__(self, o): return self._op("multiply", o, self)
    def __truediv__(self, o): return self._op("divide", self, o)
    def __rtruediv__(self, o): return self._op("divide", o, self)
    def __neg__(self): return Sym(self.tape, self.id, not self.neg)
    __iadd__, __isub__, __imul__ = __add__, __sub__, __mul__

    def __array_ufunc__(self, ufunc, method, *inputs, **kw):
        if method != "__call__" or ufunc.nout != 1:
            return NotImplemented
        return self.tape.op(ufunc.__name__, inputs)  # out= is ignored: the program allocates its own buffers


class Tape:
    def __init__(self):
        self.ops, self.n_inputs, self.cse = [], 0, {}

    def input(self):
        self.n_inputs += 1
        return Sym(self, -self.n_inputs)  # inputs: negative ids

    def record(self, name, args):
        key_args = tuple(a.id if isinstance(a, Sym) else ("c", float(a)) for a in args)
        key = (name, tuple(sorted(key_args, key=repr)) if name in _COMMUTE else key_args)
        if key not in self.cse:
            self.ops.append((name, key_args))
            self.cse[key] = Sym(self, len(self.ops) - 1)
        return self.cse[key]

    def plain(self, a):
        """a as it is (the negation recorded if it carries one)."""
        if isinstance(a, Sym) and a.neg:
            return self.record("negative", (Sym(self, a.id),))
        return a

    def op(self, name, args):
        S = lambda x: isinstance(x, Sym)  # noqa: E731
        if name == "negative":
            return -args[0]
        if name in ("add", "subtract"):
            a, b = args
            if not S(a) and not S(b):
                return a + b if name == "add" else a - b
            na, nb = S(a) and a.neg, S(b) and b.neg
            ua = Sym(self, a.id) if S(a) else a
            ub = Sym(self, b.id) if S(b) else b
            # the value is (-1)^na ua + (-1)^(nb + sub) ub
            sb = nb != (name == "subtract")
            if not na and not sb:
                return self.record("add", (ua, ub))
            if not na and sb:
                return self.record("subtract", (ua, ub))
            if na and not sb:
                return self.record("subtract", (ub, ua))
            return -self.record("add", (ua, ub))
        if name in ("multiply", "divide"):
            a, b = args
            neg = (S(a) and a.neg) != (S(b) and b.neg)
            ua = Sym(self, a.id) if S(a) else a
            ub = Sym(self, b.id) if S(b) else b
            if neg and not S(ua):
                ua, neg = -ua, False
            elif neg and not S(ub):
                ub, neg = -ub, False
            r = self.record(name, (ua, ub))
            return -r if neg else r
        if name == "absolute":
            return self.record(name, (Sym(self, args[0].id),))
        return self.record(name, tuple(self.plain(a) for a in args))


def compile_kernel(kern, dump=None):
    """Record kern.measures_cs on symbols and return (function(cq, sq, buffers) -> 3 arrays, number of buffers,
    number of operations)."""
    tape = Tape()
    n = kern.n
    cq = [tape.input() for _ in range(n)]
    sq = [tape.input() for _ in range(n)]
    outs = [tape.plain(o).id for o in kern.measures_cs(cq, sq)]
    ops = tape.ops
    # dead values: keep only what the outputs need
    live = set(outs)
    keep = [False] * len(ops)
    for k in range(len(ops) - 1, -1, -1):
        if k in live:
            keep[k] = True
            live.update(a for a in ops[k][1] if not isinstance(a, tuple) and a >= 0)
    last = {}
    for k in range(len(ops)):
        if keep[k]:
            for a in ops[k][1]:
                if not isinstance(a, tuple) and a >= 0:
                    last[a] = k
    for o in outs:
        last[o] = len(ops)
    # buffers: a value's buffer is free after its last use (and may be the output of that very operation)
    free, buf, nbuf, lines = [], {}, 0, []
    for k, (name, args) in enumerate(ops):
        if not keep[k]:
            continue
        for a in set(args):
            if not isinstance(a, tuple) and a >= 0 and last[a] == k:
                free.append(buf[a])
        if free:
            b = free.pop()
        else:
            b, nbuf = nbuf, nbuf + 1
        buf[k] = b

        def ref(a):
            if isinstance(a, tuple):
                return repr(a[1])
            if a >= 0:
                return f"b{buf[a]}"
            return f"cq{-a - 1}" if -a - 1 < n else f"sq{-a - 1 - n}"
        lines.append(f"    {name}({', '.join(ref(a) for a in args)}, out=b{b})")
    nops = len(lines)
    head = (f"def prog({', '.join(f'cq{i}' for i in range(n))}, {', '.join(f'sq{i}' for i in range(n))}, B):\n"
            f"    {', '.join(f'b{i}' for i in range(nbuf))}, = B\n")
    src = head + "\n".join(lines) + f"\n    return {', '.join(f'b{buf[o]}' for o in outs)}\n"
    if dump:
        with open(dump, "w") as fh:
            fh.write(f"# generated by sweep_numpy_panda.py: {nops} numpy operations, {nbuf} buffers\n"
                     "from numpy import *\n\n" + src)
    names = {op for op, _ in ops}
    env = {nm: getattr(np, nm) for nm in names}
    exec(compile(src, "<sweep_numpy_panda program>", "exec"), env)
    return env["prog"], nbuf, nops


class Compiled:
    def __init__(self, kern, dump=None):
        self.kern = kern
        self.prog, self.nbuf, self.nops = compile_kernel(kern, dump)
        self.bufs = {}

    def measures(self, q):
        N = q.shape[1]
        if N not in self.bufs:
            self.bufs[N] = [np.empty(N) for _ in range(self.nbuf)]
        cq, sq = np.cos(q), np.sin(q)
        return self.prog(*cq, *sq, self.bufs[N])  # views of the buffers: copy before the next call


# ------------------------------------------------------------------ driver
def pinocchio_measures(urdf, qs):
    """The reference: Pinocchio per configuration, exactly as the Pinocchio peer sweep_pinocchio_panda.py."""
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
    ap.add_argument("--eager", action="store_true", help="run the kernel on arrays, not its recorded program")
    ap.add_argument("--dump", help="write the generated straight-line program to this file")
    a = ap.parse_args()
    ch = Chain(a.urdf, TIP, FORCE_LINK, FORCE_POINT)
    kern = Kernel(ch)
    if not a.eager:
        kern = Compiled(kern, a.dump)
        print(f"[numpy-panda] program: {kern.nops} numpy operations per chunk, {kern.nbuf} buffers")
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
