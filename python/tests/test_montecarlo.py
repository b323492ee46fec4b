"""montecarlo() against `forcesweep montecarlo`: the columns of rollouts.csv, the summary, the trajectories."""

import json

import numpy as np
import pytest

import forcesweep as fs
from conftest import gpu_devices

STUDY_TOML = """\
rollouts = 10
duration = 0.4
seed = 7
batch = 4
inverses = ["pinv", "dyn"]
save_trajectories = [1]
trajectory_every = 20
kg_on = 0.1
[force]
magnitude = { uniform = [50.0, 150.0] }
direction = { uniform = [0.0, 360.0] }
position = { uniform = [0.05, 1.0] }
onset = 0.05
duration = { uniform = [0.1, 0.2] }
"""

STUDY = {
    "rollouts": 10,
    "duration": 0.4,
    "seed": 7,
    "batch": 4,
    "inverses": ["pinv", "dyn"],
    "save_trajectories": [1],
    "trajectory_every": 20,
    "kg_on": 0.1,
    "force": {"magnitude": {"uniform": [50.0, 150.0]}, "direction": {"uniform": [0, 360]},
              "position": {"uniform": [0.05, 1.0]}, "onset": 0.05, "duration": {"uniform": [0.1, 0.2]}},
}

INTS = {"index", "disturbance", "link"}
FLAGS = {"optimised", "diverged"}
TEXTS = {"inverse", "strategy", "reason"}


def assert_is_the_csv(res, path):
    lines = path.read_text().strip().split("\n")
    header = lines[0].split(",")
    rows = [line.split(",") for line in lines[1:]]
    assert header == fs.columns(4) == res["summary"]["columns"]
    for j, name in enumerate(header):
        col, text = res[name], [r[j] for r in rows]
        assert len(col) == len(rows), name
        if name in INTS:
            assert col.dtype == np.int64 and col.tolist() == [int(t) for t in text], name
        elif name in FLAGS:
            assert col.dtype == np.bool_ and col.tolist() == [t == "1" for t in text], name
        elif name in TEXTS:
            assert [v.replace(",", ";") for v in col.tolist()] == text, name
        else:
            assert col.dtype == np.float64, name
            assert np.array_equal(col, np.array([float(t) for t in text]), equal_nan=True), name


@pytest.mark.parametrize("device", gpu_devices())
def test_a_small_study_equals_the_cli_study(cli, tmp_path, device):
    toml = tmp_path / "study.toml"
    toml.write_text(STUDY_TOML)
    out = tmp_path / "mc"
    cli("montecarlo", "--config", toml, f"--{device}", "--out", out)
    for res in (fs.montecarlo(toml, device=device), fs.montecarlo(STUDY, device=device)):
        assert res["engine"] == device
        assert len(res["index"]) == 10 * 2 * 2
        assert_is_the_csv(res, out / "rollouts.csv")
        assert res["summary"] == json.loads((out / "summary.json").read_text())
        assert res["device"] == json.loads((out / "run.json").read_text())["device"]
        names = sorted(p.name for p in (out / "trajectories").iterdir())
        assert sorted(res["trajectories"]) == names and len(names) == 4
        for name in names:
            want = np.loadtxt(out / "trajectories" / name, delimiter=",", skiprows=1)
            t = res["trajectories"][name]
            got = np.column_stack([t["t"], t["e_norm"], t["s"], t["q"]])
            assert np.array_equal(got, want), name


def test_the_default_study_is_the_cli_default():
    d = fs.default_study()
    assert d["rollouts"] == 1024 and d["inverses"] == ["dyn"] and d["arm"] == "paper"
    assert d["optimise"] == ["2:1.0"] and d["initial"]["q_free"] == [2.2, -1.2]


def test_bad_studies_raise_value_error_with_the_cli_message(cli_error, tmp_path):
    for text in ('arm = "nosuch"\n', "rollouts = 4\ncolour = 1\n", "rollouts = 4\nduration = -1.0\n"):
        bad = tmp_path / "bad.toml"
        bad.write_text(text)
        want = cli_error("montecarlo", "--config", bad, "--cpu", "--out", tmp_path / "x")
        with pytest.raises(ValueError) as e:
            fs.montecarlo(bad, device="cpu")
        assert str(e.value) == want
    with pytest.raises(ValueError, match="colour"):
        fs.montecarlo({"rollouts": 4, "colour": 1})
    with pytest.raises(ValueError, match="device"):
        fs.montecarlo({"rollouts": 4}, device="fpga")


PANDA = {
    "arm": "panda",
    "rollouts": 4,
    "duration": 0.2,
    "save_trajectories": [2],
    "force": {"magnitude": 30.0, "position": {"uniform": [0.0, 1.0]}, "radius": 0.05, "onset": 0.02,
              "cone": {"axis": [0.0, 0.0, -1.0], "half_angle": 45.0}},
}


@pytest.mark.parametrize("device", gpu_devices())
def test_a_panda_study_equals_the_cli_study(cli, tmp_path, device):
    d = fs.default_study("panda")
    assert d["arm"] == "panda" and d["optimise"] == ["panda_link4:-0.04125,0.192,0"] and d["kg"] == -200.0
    assert "q_free" not in d["initial"] and d["force"]["radius"] == 0.06
    toml = tmp_path / "panda.toml"
    toml.write_text(
        'arm = "panda"\nrollouts = 4\nduration = 0.2\nsave_trajectories = [2]\n[force]\nmagnitude = 30.0\n'
        "position = { uniform = [0.0, 1.0] }\nradius = 0.05\nonset = 0.02\n"
        "cone = { axis = [0.0, 0.0, -1.0], half_angle = 45.0 }\n"
    )
    out = tmp_path / "mc"
    cli("montecarlo", "--config", toml, f"--{device}", "--out", out)
    res = fs.montecarlo(PANDA, device=device)
    header = (out / "rollouts.csv").read_text().split("\n")[0].split(",")
    assert header == fs.columns(7, spatial=True) == res["summary"]["columns"]
    assert res["summary"] == json.loads((out / "summary.json").read_text())
    # every push points within 45° of straight down
    f = np.column_stack([res["fx"], res["fy"], res["fz"]])
    assert np.all(-f[:, 2] / np.linalg.norm(f, axis=1) >= np.cos(np.radians(45.0)) - 1e-12)
    assert res["limit_joint"].dtype == np.int64
