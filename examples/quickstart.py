#!/usr/bin/env python3
"""forcesweep from Python, in three steps (runs as a script, headless; cells for a notebook):

1. the measures of the paper's arm at its q0 with the force at the end of link 2;
2. s over the redundant space of the paper's case (tip held at [0, 2.2], 256² cells of (q1, q2));
3. a small Monte Carlo study: 64 disturbances of 100 N, each run without and with optimisation of s.

    pip install ./python matplotlib
    python examples/quickstart.py [OUT.png]      # default: a PNG in the temporary directory

Writes one PNG with the s map, the arm at q0 and at the minimum of s, and the study's improvement ratios.
"""

import os
import sys
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import forcesweep as fs  # noqa: E402

# %% 1. One configuration: the paper's q0, F0 = [50, -86.6] N at the end of link 2
arm = fs.Arm.paper()
q0 = np.array([2.2, -1.2, 1.77, -2.58])
ev = fs.evaluate(arm, q0, "2:1.0", force=[50, -86.6])
print(f"tip x = {ev['x'].round(6)}, A_F = {ev['point'].round(6)}")
print(f"psi (J+) = {ev['psi_pinv']:.6f}, psi (Jbar) = {ev['psi_dyn']:.6f}, s = {ev['s']:.6f}")
print(f"grad s = {ev['grad_s'].round(6)}, F_eq (Jbar) = {ev['f_eq_dyn'].round(4)} N")

# %% 2. s over the redundant space (the GPU if there is one, else the f64 path)
res = fs.sweep(arm, target=[0.0, 2.2], at="2:1.0", grid=256)
s = res.field("minus", "s")  # (256, 256), NaN outside the redundant space
best = res.summary[0]["minus"]["s"]
print(f"sweep on {res.device}: min s = {best['min']:.6f} at q = {np.round(best['q_at_min'], 4)}")

# %% 3. A small Monte Carlo study: 64 disturbances, 1 s each, without and with optimisation
study = fs.default_study() | {"rollouts": 64, "duration": 1.0}
mc = fs.montecarlo(study)
order = np.lexsort((mc["disturbance"], mc["optimised"]))  # without, then with; by disturbance
max_e = mc["max_e"][order].reshape(2, -1)
ratio = max_e[1] / max_e[0]
worse = mc["summary"]["by_inverse"]["dyn"]["fraction_worse"]
print(f"Monte Carlo: {len(ratio)} pairs on {mc['device']}; optimisation worse in {100 * worse:.1f} %")


# %% The figure
def joints(q):
    """Joint positions (base first, tip last) of the paper's arm at q."""
    angles = np.cumsum(q)
    lengths = [link["length"] for link in arm.links]
    steps = np.column_stack([lengths * np.cos(angles), lengths * np.sin(angles)])
    return np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])


fig, (ax_map, ax_arm, ax_mc) = plt.subplots(
    1, 3, figsize=(16, 5), layout="constrained", gridspec_kw={"width_ratios": [1.2, 0.9, 1.0]}
)
q1, q2 = res.axes
im = ax_map.pcolormesh(q1, q2, s.T, shading="nearest", cmap="viridis")
ax_map.set_facecolor("0.85")
ax_map.plot(*q0[:2], "w^", ms=9, mec="k", label="q0")
ax_map.plot(*best["q_at_min"][:2], "rx", ms=10, mew=2, label="min s")
ax_map.set(xlabel="q1 (rad)", ylabel="q2 (rad)", title="s over the redundant space (elbow minus)")
ax_map.legend(loc="upper right")
fig.colorbar(im, ax=ax_map, label="s (m/s² per N)")

for q, style, label in ((q0, "o-", "q0"), (np.array(best["q_at_min"]), "s--", "min s")):
    p = joints(q)
    ax_arm.plot(p[:, 0], p[:, 1], style, lw=2, label=f"{label}: s = {fs.evaluate(arm, q, '2:1.0')['s']:.3f}")
ax_arm.plot(0.0, 2.2, "k+", ms=14, mew=2, label="target")
ax_arm.set(xlabel="x (m)", ylabel="y (m)", title="the arm at q0 and at the minimum of s", aspect="equal",
           xlim=(-2.2, 1.6), ylim=(-0.3, 3.3))
ax_arm.legend(loc="upper right", fontsize="small")

ax_mc.hist(np.log10(ratio), bins=20, color="tab:orange", edgecolor="k")
ax_mc.axvline(0.0, color="k", lw=1)
ax_mc.set(xlabel="log10(max ‖e‖ with / without optimisation)", ylabel="disturbances",
          title=f"Monte Carlo: {len(ratio)} disturbances of 100 N")

out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(tempfile.gettempdir(), "forcesweep-quickstart.png")
fig.savefig(out, dpi=110)
print(f"wrote {out}")
