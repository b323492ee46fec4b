"""sweep() against `forcesweep sweep`: the same bytes in every field, the same summary."""

import json

import numpy as np
import pytest

import forcesweep as fs
from conftest import gpu_devices


def assert_same_fields(res, out, points, measures):
    """Every field of `res` has exactly the bytes of the data of the CLI's .npy file of the same name."""
    for branch in ("plus", "minus"):
        for k in range(points):
            for m in fs.MEASURES:
                path = out / f"{branch}_{m}_p{k}.npy"
                if m not in measures:
                    assert not path.exists()
                    with pytest.raises(ValueError, match="was not kept"):
                        res.field(branch, m, k)
                    continue
                want = np.load(path)
                got = res.field(branch, m, k)
                assert got.dtype == want.dtype == np.float32
                assert got.shape == want.shape == tuple(res.shape)
                assert got.tobytes() == want.tobytes(), f"{branch} {m} p{k}"
                assert np.array_equal(got, want, equal_nan=True)
        valid = np.load(out / f"{branch}_valid.npy")
        assert valid.dtype == np.uint8
        got = res.valid(branch)
        assert got.dtype == np.bool_ and got.shape == valid.shape
        assert got.astype(np.uint8).tobytes() == valid.tobytes()
        q = np.load(out / f"{branch}_q.npy")
        assert res.q(branch).shape == q.shape == (*res.shape, len(res.shape) + 2)
        assert res.q(branch).tobytes() == q.tobytes()


@pytest.mark.parametrize("device", gpu_devices())
def test_the_paper_sweep_is_the_cli_npy_files_bit_for_bit(cli, tmp_path, device):
    out = tmp_path / "cli"
    cli("sweep", "--arm", "paper", "--target", "0,2.2", "--at", "2:1.0", "--grid", "256",
        f"--{device}", "--out", out)
    res = fs.sweep(fs.Arm.paper(), [0, 2.2], "2:1.0", grid=256, device=device)
    assert res.engine == device and res.shape == [256, 256] and res.points == [(2, 1.0)]
    assert_same_fields(res, out, 1, fs.MEASURES)
    summary = json.loads((out / "summary.json").read_text())
    assert res.summary == summary["results"]
    assert res.device == json.loads((out / "run.json").read_text())["device"]
    assert len(res.axes) == 2
    for axis in res.axes:
        assert np.array_equal(axis, np.linspace(-np.pi, np.pi, 256))
    # the figures' numbers: NaN exactly outside the redundant space, the minimum at its argmin
    s = res.field("minus", "s")
    assert np.array_equal(np.isnan(s), ~res.valid("minus"))
    st = res.summary[0]["minus"]["s"]
    assert s[tuple(st["argmin"])] == np.nanmin(s) == np.float32(st["min"])
    with pytest.raises(ValueError, match="read-only"):
        s[0, 0] = 1.0


@pytest.mark.parametrize("device", gpu_devices())
def test_options_points_and_three_free_joints_as_on_the_command_line(cli, tmp_path, device):
    out = tmp_path / "cli"
    cli("sweep", "--arm", "paper:5", "--target", "0.5,2.5", "--at", "1:0.5", "--at", "3:0.25",
        "--grid", "14,11,9", "--range", "-2,2.5", "--force-dir", "0.3,-1", "--fields", "psi_f_dyn,s",
        f"--{device}", "--out", out)
    res = fs.sweep("paper:5", (0.5, 2.5), ["1:0.5", "3:0.25"], grid=[14, 11, 9], device=device,
                   range=(-2, 2.5), force_dir=np.array([0.3, -1]), fields=["psi_f_dyn", "s"])
    assert res.shape == [14, 11, 9] and res.points == [(1, 0.5), (3, 0.25)]
    assert_same_fields(res, out, 2, ["psi_f_dyn", "s"])
    assert res.summary == json.loads((out / "summary.json").read_text())["results"]
    assert [a.tolist() for a in res.axes] == [np.linspace(-2, 2.5, c).tolist() for c in (14, 11, 9)]


def test_summary_only_and_body_sweeps_equal_the_cli(cli, tmp_path):
    out = tmp_path / "none"
    cli("sweep", "--target", "0,2.2", "--at", "4:0.5", "--grid", "64", "--fields", "none", "--cpu",
        "--out", out)
    res = fs.sweep("paper", [0, 2.2], "4:0.5", grid=64, device="cpu", fields="none")
    assert res.summary == json.loads((out / "summary.json").read_text())["results"]
    for call in (lambda: res.field("plus", "s"), lambda: res.valid("plus"), lambda: res.q("minus")):
        with pytest.raises(ValueError, match="was not kept"):
            call()
    out = tmp_path / "body"
    cli("sweep", "--target", "0,2.2", "--body", "2", "--grid", "32", "--cpu", "--out", out)
    res = fs.sweep(fs.Arm.paper(), [0, 2.2], body=2, grid=32, device="cpu")
    assert len(res.points) == 8
    assert res.summary == json.loads((out / "summary.json").read_text())["results"]


# (Python keyword arguments, the CLI flags that say the same)
BAD = [
    (dict(grid=2.5), {"--grid": "2.5"}),
    (dict(grid=0), {"--grid": "0"}),
    (dict(grid=[4, 4, 4]), {"--grid": "4,4,4"}),
    (dict(at="9:1.0"), {"--at": "9:1.0"}),
    (dict(at="2:x"), {"--at": "2:x"}),
    (dict(at="2:3.5"), {"--at": "2:3.5"}),
    (dict(range=(1, 0)), {"--range": "1,0"}),
    (dict(force_dir=(0, 0)), {"--force-dir": "0,0"}),
    (dict(target=(0, float("nan"))), {"--target": "0,NaN"}),
    (dict(fields="psi,s"), {"--fields": "psi,s"}),
    (dict(arm="paper:2", target=(0, 1)), {"--arm": "paper:2", "--target": "0,1"}),
    (dict(arm="no/such/arm.toml"), {"--arm": "no/such/arm.toml"}),
]


@pytest.mark.parametrize("kwargs,flags", BAD, ids=[" ".join(f.values()) for _, f in BAD])
def test_bad_input_raises_value_error_with_the_cli_message(cli_error, tmp_path, kwargs, flags):
    args = dict(arm="paper", target=(0, 2.2), at="2:1", grid=8, device="cpu") | kwargs
    flags = {"--target": "0,2.2", "--at": "2:1", "--grid": "8"} | flags
    want = cli_error("sweep", "--cpu", "--out", tmp_path / "x", *[x for kv in flags.items() for x in kv])
    with pytest.raises(ValueError) as e:
        fs.sweep(**args)
    assert str(e.value) == want
    assert not (tmp_path / "x").exists()


def test_bad_names_raise_value_error():
    res = fs.sweep("paper", (0, 2.2), "2:1", grid=6, device="cpu")
    with pytest.raises(ValueError, match="branch"):
        res.field("up", "s")
    with pytest.raises(ValueError, match="measure"):
        res.field("plus", "psi")
    with pytest.raises(ValueError, match="point 1"):
        res.field("plus", "s", 1)
    with pytest.raises(ValueError, match="device"):
        fs.sweep("paper", (0, 2.2), "2:1", grid=6, device="tpu")
