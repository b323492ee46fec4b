"""examples/quickstart.py runs as a script and writes its PNG."""

import subprocess
import sys

import pytest

from conftest import ROOT


def test_quickstart_runs_and_writes_its_png(tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "quickstart.png"
    p = subprocess.run([sys.executable, str(ROOT / "examples" / "quickstart.py"), str(out)],
                       capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "min s = 0.0581" in p.stdout and f"wrote {out}" in p.stdout
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert (width, height) == (1760, 550)
