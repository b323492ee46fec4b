"""Type stubs of forcesweep (the Python half in __init__.py, the native half in _forcesweep)."""

import os
from collections.abc import Mapping, Sequence
from typing import Any, Literal, Optional, Union

import numpy as np
import numpy.typing as npt

__version__: str
MEASURES: list[str]
"""The measures of a sweep, in field order: psi_pinv, psi_dyn, psi_f_pinv, psi_f_dyn, s."""

Points = Union[str, Sequence[str]]
"""Force points as the CLI writes them: "LINK:DIST" (link from 1, metres from its joint), or a list."""
Device = Literal["auto", "cpu", "gpu"]
Config = Union[Mapping[str, Any], str, os.PathLike[str]]
Pair = Union[Sequence[float], npt.NDArray[np.floating[Any]]]

class Arm:
    """A planar n-link arm: link lengths, masses, COMs, inertias, friction, payload and gravity.

    Arm.from_urdf(path, tip) gives a spatial UrdfArm instead."""

    @staticmethod
    def paper(n: Optional[int] = None) -> Arm:
        """The paper's arm (Appendix A): 4 links, or its first n links (n ≥ 2)."""
    @staticmethod
    def from_toml(path: Union[str, os.PathLike[str]]) -> Arm:
        """An arm from a TOML arm file (gravity, payload, one [[links]] table per link)."""
    @staticmethod
    def from_spec(spec: str) -> Arm:
        """An arm from the CLI's --arm value: "paper", "paper:N" or a path to a TOML arm file."""
    @staticmethod
    def from_urdf(path: Union[str, os.PathLike[str]], tip: Optional[str] = None) -> UrdfArm:
        """A spatial arm from a URDF file (or "panda"): the chain from the root link to tip, position task."""
    @property
    def n(self) -> int:
        """The number of links (joints)."""
    @property
    def spec(self) -> str:
        """The arm as the CLI's --arm names it (what config dicts may give as "arm")."""
    @property
    def links(self) -> list[dict[str, float]]:
        """The links, base first: dicts of length, mass, com, inertia, friction."""
    @property
    def payload(self) -> float: ...
    @property
    def gravity(self) -> float: ...
    @property
    def reach(self) -> float:
        """The sum of the link lengths (m)."""
    def to_toml(self) -> str:
        """The arm in the TOML arm-file format."""

class UrdfArm:
    """A spatial arm from URDF: its moving joints (q in chain order, root first), the tip link's origin as the
    task point (m = 3); force points "LINK:X,Y,Z" in that link's frame. evaluate() takes it; the sweeps and
    studies are planar."""

    @staticmethod
    def panda(tip: Optional[str] = None) -> UrdfArm:
        """The Franka Panda of example-robot-data (compiled in), tip panda_hand unless tip is given."""
    @property
    def n(self) -> int:
        """The number of moving joints."""
    @property
    def spec(self) -> str:
        """The file or preset it was loaded from."""

class SweepResult:
    """The result of sweep(): fields with the grid's shape, the axes and the summary."""

    summary: list[dict[str, Any]]
    """summary.json's "results": per force point (index, link, dist), per branch ("plus", "minus") and measure:
    min, argmin, q_at_min, max, mean, valid_cells, nonfinite_cells, cells_within_1_2_min."""
    axes: list[npt.NDArray[np.float64]]
    """The values of each free joint q1…q_{n−2} (numpy linspace, endpoints included)."""
    device: str
    engine: Literal["gpu", "cpu"]
    shape: list[int]
    points: list[tuple[int, float]]
    """The force points as (link from 1, distance)."""
    elapsed_s: float
    def field(
        self, branch: Literal["plus", "minus"], measure: str, point: int = 0
    ) -> npt.NDArray[np.float32]:
        """A measure's field (float32, the grid's shape, NaN outside the redundant space, +inf where J is
        singular in f32): the values of the CLI's {branch}_{measure}_p{point}.npy. Read-only."""
    def valid(self, branch: Literal["plus", "minus"]) -> npt.NDArray[np.bool_]:
        """Where the last two joints reach the target (the CLI's {branch}_valid.npy, as bool)."""
    def q(self, branch: Literal["plus", "minus"]) -> npt.NDArray[np.float32]:
        """Every joint of every cell (float32, grid × n, NaN outside): the CLI's {branch}_q.npy."""

def evaluate(
    arm: Union[Arm, UrdfArm, str],
    q: npt.ArrayLike,
    at: Points,
    force: Optional[Pair] = None,
    weights: Optional[Sequence[float]] = None,
    errors: Literal["raise", "nan"] = "raise",
) -> dict[str, Any]:
    """Every measure of `forcesweep eval` at a batch of configurations q (N, n) or (n,): x, jacobian,
    inertia, jacobian_condition, ok, and per force point point, force_jacobian, psi_pinv, psi_dyn, s, grad_s,
    reduced_inertia (with force: psi_f_*, f_eq_*, tau_eq_*, lemma2, lemma3; with weights: *_weighted)."""

def sweep(
    arm: Union[Arm, str],
    target: Pair,
    at: Optional[Points] = None,
    grid: Union[int, Sequence[int]] = 256,
    device: Device = "auto",
    range: Optional[Pair] = None,
    force_dir: Optional[Pair] = None,
    fields: Union[str, Sequence[str]] = "all",
    body: Optional[int] = None,
) -> SweepResult:
    """ψ, ψ_F and s over a grid of the redundant space, as `forcesweep sweep` computes them."""

def simulate(config: Config, every: int = 1) -> dict[str, Any]:
    """A closed-loop run (the simulate config as a dict or a TOML file): t, q, qd, x, e, e_norm, s, tau
    (the columns of trajectory.csv), summary (summary.json) and elapsed_s."""

def scenario(name: Literal["paper-hold", "paper-line", "paper-line-without"]) -> dict[str, Any]:
    """The config of a preset run as a dict."""

def montecarlo(study: Optional[Config] = None, device: Device = "auto") -> dict[str, Any]:
    """A Monte Carlo force study: one array per column of rollouts.csv, summary (summary.json),
    trajectories, device, engine, elapsed_s."""

def default_study(arm: str = "paper") -> dict[str, Any]:
    """The default Monte Carlo study of an arm (planar or URDF) as a dict."""

def columns(n: int, spatial: bool = False) -> list[str]:
    """The column names of rollouts.csv (and of montecarlo's result) for an n-joint arm, planar or spatial."""

def gpu_adapter() -> Optional[str]:
    """The GPU adapter forcesweep uses ("name (backend, type)"), or None where there is none."""
