"""Shared fixtures: the CLI binary the Python results are compared with, and the GPU check.

The binary is $FORCESWEEP_BIN, or target/release/forcesweep of this repository (built with
`cargo build --release --bin forcesweep` when it is missing).
"""

import os
import subprocess
from pathlib import Path

import pytest

import forcesweep as fs

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cli_bin():
    path = os.environ.get("FORCESWEEP_BIN")
    if path:
        return Path(path)
    path = ROOT / "target" / "release" / "forcesweep"
    if not path.exists():
        subprocess.run(
            ["cargo", "build", "--release", "--bin", "forcesweep"], cwd=ROOT, check=True
        )
    return path


@pytest.fixture(scope="session")
def cli(cli_bin):
    """Runs the CLI: cli(*args, ok=True) → CompletedProcess (text); ok=True asserts exit status 0."""

    def run(*args, ok=True):
        p = subprocess.run(
            [str(cli_bin), *map(str, args)], capture_output=True, text=True, cwd=ROOT
        )
        if ok:
            assert p.returncode == 0, p.stderr
        return p

    return run


@pytest.fixture(scope="session")
def cli_error(cli):
    """The CLI's error for bad input (exit status 1), without its "error: " prefix: one line, except for the
    TOML parser's errors, which quote the offending line of the file."""

    def run(*args):
        p = cli(*args, ok=False)
        assert p.returncode == 1, p.stderr
        assert p.stderr.startswith("error: ") and p.stderr.count("error: ") == 1, p.stderr
        return p.stderr[len("error: "):].rstrip("\n")

    return run


def gpu_devices():
    """The devices to compare on: always "cpu"; "gpu" where an adapter is found (and, under
    FORCESWEEP_REQUIRE_GPU=1 as in CI, a failing test instead of a skip where none is)."""
    params = [pytest.param("cpu", id="cpu")]
    if fs.gpu_adapter() is not None or os.environ.get("FORCESWEEP_REQUIRE_GPU") == "1":
        params.append(pytest.param("gpu", id="gpu"))
    else:
        params.append(
            pytest.param("gpu", id="gpu", marks=pytest.mark.skip(reason="no GPU adapter"))
        )
    return params
