"""forcesweep from Python: the force sensitivity measures of Žlajpah & Nemec for redundant planar arms.

Numpy arrays in and out, computed by the forcesweep library in memory (no subprocess, no files):

- ``Arm.paper()``, ``Arm.paper(n)``, ``Arm.from_toml(path)``: planar arms; ``Arm.from_urdf(path, tip)`` and
  ``UrdfArm.panda()``: spatial arms from URDF (for ``evaluate``; the sweeps and studies are planar);
- ``evaluate(arm, q, at, force=None)``: every measure of ``forcesweep eval`` and the gradient of s at a batch of
  configurations (f64, parallel);
- ``sweep(arm, target, at, grid)``: ψ, ψ_F and s over a grid of the redundant space (GPU or f64), the fields
  as arrays with the same values as the CLI's ``.npy`` files and the summary of ``summary.json``;
- ``simulate(config)``: a closed-loop run (the CLI's ``simulate`` config, a dict or a TOML file);
- ``montecarlo(study)``: a Monte Carlo force study (the CLI's ``montecarlo`` config), its rows as columns.

Force points are written as on the command line: ``"LINK:DIST"`` (link from 1, metres from its joint), one
string or a list. Bad input raises ``ValueError`` with the command line's one-line message; long calls release
the GIL and stop with ``KeyboardInterrupt`` on Ctrl-C.
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Mapping

import numpy as np

from . import _forcesweep as _native
from ._forcesweep import MEASURES, Arm, SweepResult, UrdfArm, __version__, columns, gpu_adapter

__all__ = [
    "Arm",
    "UrdfArm",
    "SweepResult",
    "MEASURES",
    "evaluate",
    "sweep",
    "simulate",
    "montecarlo",
    "scenario",
    "default_study",
    "columns",
    "gpu_adapter",
    "__version__",
]

# keys of evaluate's result that belong to a configuration, not to a force point
_CONFIGURATION_KEYS = {"x", "jacobian", "inertia", "jacobian_condition", "ok"}


def _points(at):
    """`at` as a list of "LINK:DIST" strings, and whether it was one string."""
    if isinstance(at, str):
        return [at], True
    points = list(at)
    if not all(isinstance(p, str) for p in points):
        raise TypeError('at: give force points as "LINK:DIST" strings, e.g. "2:1.0"')
    return points, False


def _floats(values, name, count=None):
    if values is None:
        return None
    v = [float(x) for x in np.ravel(np.asarray(values, dtype=np.float64))]
    if count is not None and len(v) != count:
        raise ValueError(f"{name}: expected {count} numbers, got {len(v)}")
    return v


def evaluate(arm, q, at, force=None, weights=None, errors="raise"):
    """Every measure of ``forcesweep eval`` at a batch of configurations (f64 reference path, rows in parallel).

    arm: an ``Arm`` or its name ("paper", "paper:N", a TOML arm file), or a ``UrdfArm`` (then ``at`` is
    "LINK:X,Y,Z", the point in that link's frame, ``force`` has three components, and the vectors and
    Jacobians have three rows: the tip link origin's position task).
    q: joint angles (rad, relative), shape (N, n), or (n,) for one configuration (the N axis is dropped).
    at: the force point "LINK:DIST", or a list of them (the results then have a point axis P after N).
    force: F₀ = (FX, FY) in newtons; adds ψ_F, F_eq, τ_eq and the lemma checks.
    weights: the diagonal of W (n values > 0); adds the weighted inverse J_W⁺ (eq. 27) as ``*_weighted``.
    errors: "raise" (a ValueError for the first configuration that fails, e.g. J singular) or "nan" (its
        values NaN, ``ok`` False).

    Returns a dict of arrays: ``x`` (N, 2), ``jacobian`` (N, 2, n), ``inertia`` (N, n, n),
    ``jacobian_condition`` (N,), ``ok`` (N,); per force point ``point`` (N, [P,] 2), ``force_jacobian``
    (N, [P,] 2, n), ``psi_pinv``, ``psi_dyn`` (N, [P]), ``s``, ``grad_s`` (N, [P,] n: ∂s/∂q, analytic),
    ``reduced_inertia`` (N, [P,] 2, 2; NaN where J H⁻¹ J_Fᵀ is singular); with ``force`` also ``psi_f_pinv``,
    ``psi_f_dyn``, ``f_eq_pinv``, ``f_eq_dyn`` (…, 2), ``tau_eq_pinv``, ``tau_eq_dyn`` (…, n), ``lemma2``,
    ``lemma3`` (bool); with ``weights`` the ``*_weighted`` twins. The values are those of
    ``forcesweep eval --json``.
    """
    qa = np.asarray(q, dtype=np.float64)
    if qa.ndim not in (1, 2):
        raise ValueError(f"q: expected shape (N, n) or (n,), got {qa.shape}")
    single = qa.ndim == 1
    q2 = np.ascontiguousarray(qa.reshape(1, -1) if single else qa)
    points, one_point = _points(at)
    out = _native.evaluate(
        arm,
        q2,
        points,
        force=_floats(force, "force", 3 if isinstance(arm, UrdfArm) else 2),
        weights=_floats(weights, "weights"),
        errors=errors,
    )
    for key, value in out.items():
        if one_point and key not in _CONFIGURATION_KEYS:
            value = value[:, 0]
        out[key] = value[0] if single else value
    return out


_warned_cpu = False


def _fallback_notice(device, engine):
    global _warned_cpu
    if device == "auto" and engine == "cpu" and not _warned_cpu:
        _warned_cpu = True
        warnings.warn(
            "forcesweep: no GPU adapter found; using the f64 CPU path instead "
            "(install a GPU driver, or Mesa's software Vulkan: apt-get install mesa-vulkan-drivers)",
            RuntimeWarning,
            stacklevel=3,
        )


def sweep(
    arm,
    target,
    at=None,
    grid=256,
    device="auto",
    range=None,
    force_dir=None,
    fields="all",
    body=None,
):
    """ψ, ψ_F and s over a grid of the redundant space, as ``forcesweep sweep`` computes them.

    arm: an ``Arm`` or its name (n ≥ 3 links). target: the tip position (X, Y) held over the grid.
    at: the force point "LINK:DIST" or a list of them (points 0, 1, … of ``field``).
    grid: cells per free joint, one count or one per free joint q1…q_{n−2} (numpy ``linspace`` over ``range``,
        endpoints included, ``indexing="ij"``).
    device: "auto" (the GPU if there is one, else the f64 path, with a warning), "gpu" (fail without one) or
        "cpu" (the f64 reference path).
    range: (LO, HI) of every free joint, default (−π, π). force_dir: the direction of ψ_F, default (1, 0).
    fields: which fields to keep in memory: "all", "none" (only the summary: for grids too large to hold), or a
        list of measures. body: K points per link at (j/K)·length, j = 1…K (added to ``at``).

    Returns a ``SweepResult``: ``field(branch, measure, point=0)`` (float32 with the grid's shape, NaN outside
    the redundant space: the values of the CLI's ``{branch}_{measure}_p{k}.npy``), ``valid(branch)``,
    ``q(branch)``, ``axes``, ``summary`` (``summary.json``'s ``results``), ``device``, ``engine``.
    """
    points = [] if at is None else _points(at)[0]
    counts = [grid] if np.ndim(grid) == 0 else list(grid)
    if not isinstance(fields, str):
        fields = ",".join(fields)
    result = _native.sweep(
        arm,
        _floats(target, "target", 2),
        points,
        _floats(counts, "grid"),
        device=device,
        range=_floats(range, "range", 2),
        force_dir=_floats(force_dir, "force_dir", 2),
        fields=fields,
        body=body,
    )
    _fallback_notice(device, result.engine)
    return result


def _json_default(obj):
    if isinstance(obj, Arm):
        return obj.spec
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    raise TypeError(f"{type(obj).__name__} is not a config value")


def _config(config, what):
    """A config as the native functions take it: (path, None) for a file, (None, JSON text) for a dict."""
    if isinstance(config, (str, os.PathLike)):
        return os.fspath(config), None
    if isinstance(config, Mapping):
        return None, json.dumps(dict(config), default=_json_default)
    raise TypeError(f"{what}: expected a dict or the path of a TOML file, got {type(config).__name__}")


def simulate(config, every=1):
    """A closed-loop run on the f64 path, as ``forcesweep simulate --config`` runs it.

    config: a dict with the keys of the simulate TOML file (docs/reference.md: ``arm``, ``dt``, ``duration``, ``inverse``,
        gains, ``initial``, ``trajectory``, ``forces``, ``optimise``, ``gain``; ``scenario("paper-hold")``
        gives the paper's) or the path of such a file. every: log every K-th step (and the last).

    Returns a dict of the columns of the CLI's ``trajectory.csv`` as arrays: ``t`` (T,), ``q``, ``qd``,
    ``tau`` (T, n), ``x``, ``e`` (T, 2), ``e_norm``, ``s`` (T,), and ``summary`` (``summary.json``: the input,
    the resolved q0 and switches, the samples at the switches, max and RMS ‖e‖, ``diverged``).
    """
    path, text = _config(config, "config")
    return _native.simulate(path=path, json=text, every=every)


def scenario(name):
    """The config of a preset run as a dict: "paper-hold" (Figs. 11–12), "paper-line" (Fig. 13, with
    optimisation) or "paper-line-without" (Fig. 13, k_g = 0). Change it and pass it to ``simulate``."""
    return _native.scenario(name)


def default_study(arm="paper"):
    """The default Monte Carlo study of an arm (every key of the study config with its default, as
    ``forcesweep montecarlo --arm ARM`` runs it) as a dict: the paper's, or for a URDF arm ("panda", a .urdf
    file) the spatial keys (initial.q and spread, force radius and cone, a 3-D trajectory)."""
    return _native.default_study(arm)


def _trajectory(text):
    lines = text.strip().split("\n")
    header = lines[0].split(",")
    data = np.array([[float(x) for x in line.split(",")] for line in lines[1:]], dtype=np.float64)
    data = data.reshape(len(lines) - 1, len(header))
    qcols = [i for i, h in enumerate(header) if h.startswith("q")]
    return {"t": data[:, 0], "e_norm": data[:, 1], "s": data[:, 2], "q": data[:, qcols]}


def montecarlo(study=None, device="auto"):
    """A Monte Carlo force study, as ``forcesweep montecarlo --config`` runs it (in memory, batch after batch).

    study: a dict with any keys of the study TOML file (docs/reference.md; missing keys take their defaults, see
        ``default_study()``), the path of such a file, or None for the default study.
    device: "auto", "gpu" or "cpu" (as for ``sweep``).

    Returns a dict: one array per column of the CLI's ``rollouts.csv`` (names from ``columns(n)``, or
    ``columns(n, spatial=True)`` for a URDF arm's study: int64 ``index``, ``disturbance``, ``link`` (and
    ``limit_joint``); bool ``optimised``, ``diverged``; str ``inverse``, ``strategy``, ``reason``; float64
    the rest), ``summary`` (``summary.json``), ``trajectories`` (the saved ones: name → ``t``, ``e_norm``,
    ``s``, ``q``), ``device``, ``engine`` and ``elapsed_s``.
    """
    path, text = (None, None) if study is None else _config(study, "study")
    out = _native.montecarlo(path=path, json=text, device=device)
    for key in ("inverse", "strategy", "reason"):
        out[key] = np.array(out[key], dtype=str)
    out["trajectories"] = {name: _trajectory(t) for name, t in out["trajectories"]}
    _fallback_notice(device, out["engine"])
    return out
