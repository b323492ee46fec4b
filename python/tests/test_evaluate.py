"""evaluate() against `forcesweep eval --json`, batched against one by one, ∇s against differences of s."""

import json

import numpy as np
import pytest

import forcesweep as fs

Q0 = [2.2, -1.2, 1.77, -2.58]


def test_q0_equals_cli_eval_json(cli):
    ev = json.loads(cli("eval", "--arm", "paper", "--q", "2.2,-1.2,1.77,-2.58", "--at", "2:1.0",
                        "--force", "50,-86.6", "--weights", "1,2,4,8", "--json").stdout)
    r = fs.evaluate(fs.Arm.paper(), Q0, "2:1.0", force=[50, -86.6], weights=[1, 2, 4, 8])
    same = lambda got, want: np.array_equal(got, np.array(want, dtype=np.float64))  # noqa: E731
    for key in ("x", "point", "jacobian", "force_jacobian", "inertia", "jacobian_condition", "s",
                "reduced_inertia"):
        assert same(r[key], ev[key]), key
    for inv in ("pinv", "dyn", "weighted"):
        assert r[f"psi_{inv}"] == ev["psi"][inv]
        assert r[f"psi_f_{inv}"] == ev["psi_f"][inv]
        assert same(r[f"f_eq_{inv}"], ev["f_eq"][inv])
        assert same(r[f"tau_eq_{inv}"], ev["tau_eq"][inv])
    assert r["lemma2"] == ev["lemma2"] and r["lemma3"] == ev["lemma3"]
    assert r["ok"] and r["grad_s"].shape == (4,)
    # A_F on link 1: J H⁻¹ J_Fᵀ is singular, H_R null in the JSON, NaN here
    ev = json.loads(cli("eval", "--q", "2.2,-1.2,1.77,-2.58", "--at", "1:0.5", "--json").stdout)
    r = fs.evaluate("paper", Q0, "1:0.5")
    assert ev["reduced_inertia"] is None and np.isnan(r["reduced_inertia"]).all()
    assert r["s"] == ev["s"] and "psi_f_pinv" not in r


def random_q(n, rows, seed):
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, size=(rows, n))


def test_batched_equals_one_by_one():
    arm = fs.Arm.paper(5)
    q = random_q(5, 300, 1)
    at = ["2:1.0", "5:0.3", "4:0"]
    batch = fs.evaluate(arm, q, at, force=(30, 12))
    assert batch["x"].shape == (300, 2) and batch["jacobian"].shape == (300, 2, 5)
    assert batch["inertia"].shape == (300, 5, 5) and batch["s"].shape == (300, 3)
    assert batch["grad_s"].shape == (300, 3, 5) and batch["tau_eq_dyn"].shape == (300, 3, 5)
    assert batch["lemma2"].dtype == np.bool_ and batch["ok"].all()
    for i in range(0, 300, 7):
        for k, point in enumerate(at):
            one = fs.evaluate(arm, q[i], point, force=(30, 12))
            assert set(one) == set(batch)
            for key, value in one.items():
                want = batch[key][i] if key in fs._CONFIGURATION_KEYS else batch[key][i, k]
                assert np.array_equal(value, want, equal_nan=True), (i, point, key)


def test_grad_s_agrees_with_central_differences_of_s():
    arm = fs.Arm.paper()
    q = np.vstack([Q0, random_q(4, 40, 2)])
    at = ["2:1.0", "3:0.5", "4:1.0"]
    r = fs.evaluate(arm, q, at)
    h = 1e-6
    for k in range(4):
        step = np.zeros(4)
        step[k] = h
        up = fs.evaluate(arm, q + step, at)["s"]
        down = fs.evaluate(arm, q - step, at)["s"]
        diff = (up - down) / (2 * h)
        np.testing.assert_allclose(r["grad_s"][:, :, k], diff, rtol=1e-5, atol=1e-7)
    assert np.abs(r["grad_s"]).max() > 0.1


def test_singular_rows_raise_or_turn_nan(cli_error):
    q = np.array([Q0, [0.0, 0.0, 0.0, 0.0], Q0])
    want = cli_error("eval", "--q", "0,0,0,0", "--at", "2:1.0")
    with pytest.raises(ValueError) as e:
        fs.evaluate("paper", q, "2:1.0")
    assert str(e.value) == want.replace("--q 0,0,0,0", "q[1]")
    r = fs.evaluate("paper", q, "2:1.0", errors="nan")
    assert r["ok"].tolist() == [True, False, True]
    assert np.isnan(r["s"][1]) and np.isnan(r["jacobian"][1]).all()
    assert r["s"][0] == r["s"][2] == fs.evaluate("paper", Q0, "2:1.0")["s"]


BAD = [
    (dict(at="5:1.0"), ["--at", "5:1.0"]),
    (dict(at="2"), ["--at", "2"]),
    (dict(force=(0, 0)), ["--at", "2:1.0", "--force", "0,0"]),
    (dict(weights=[1, 2, 3, -1]), ["--at", "2:1.0", "--weights", "1,2,3,-1"]),
    (dict(weights=[1, 2, 3]), ["--at", "2:1.0", "--weights", "1,2,3"]),
    (dict(arm="paper:1"), ["--arm", "paper:1", "--at", "2:1.0"]),
]


@pytest.mark.parametrize("kwargs,flags", BAD, ids=[" ".join(f) for _, f in BAD])
def test_bad_input_raises_value_error_with_the_cli_message(cli_error, kwargs, flags):
    args = dict(arm="paper", q=Q0, at="2:1.0") | kwargs
    q = "2.2,-1.2,1.77,-2.58" if "arm" not in kwargs else "0"
    want = cli_error("eval", "--q", q, *flags)
    with pytest.raises(ValueError) as e:
        fs.evaluate(**args)
    assert str(e.value) == want


def test_bad_shapes_raise_value_error():
    with pytest.raises(ValueError, match="4 joints"):
        fs.evaluate("paper", np.zeros((3, 5)), "2:1.0")
    with pytest.raises(ValueError, match="shape"):
        fs.evaluate("paper", np.zeros((2, 2, 4)), "2:1.0")
    with pytest.raises(ValueError, match="not a finite number"):
        fs.evaluate("paper", [0.1, np.nan, 0.2, 0.3], "2:1.0")
    with pytest.raises(ValueError, match="errors"):
        fs.evaluate("paper", Q0, "2:1.0", errors="ignore")


PANDA_READY = [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398]


def test_a_urdf_arm_equals_cli_eval_json(cli):
    """The Panda at its ready pose, a point on panda_link4 and a 3-D force: the numbers of `eval --json`."""
    ev = json.loads(cli("eval", "--arm", "panda", "--q", ",".join(map(str, PANDA_READY)),
                        "--at", "panda_link4:0,0,0.05", "--force", "0,30,-20", "--json").stdout)
    arm = fs.Arm.from_urdf("panda")
    assert arm.n == 7 and fs.UrdfArm.panda().n == 7
    r = fs.evaluate(arm, PANDA_READY, "panda_link4:0,0,0.05", force=[0, 30, -20])
    same = lambda got, want: np.array_equal(got, np.array(want, dtype=np.float64))  # noqa: E731
    for key in ("x", "point", "jacobian", "force_jacobian", "inertia", "jacobian_condition", "s"):
        assert same(r[key], ev[key]), key
    assert r["x"].shape == (3,) and r["jacobian"].shape == (3, 7) and r["force_jacobian"].shape == (3, 7)
    for inv in ("pinv", "dyn"):
        assert r[f"psi_{inv}"] == ev["psi"][inv] and r[f"psi_f_{inv}"] == ev["psi_f"][inv]
        assert same(r[f"f_eq_{inv}"], ev["f_eq"][inv]) and same(r[f"tau_eq_{inv}"], ev["tau_eq"][inv])
    # ∇s of the spatial chain against central differences of s
    h = 1e-6
    for k in range(7):
        qp, qm = list(PANDA_READY), list(PANDA_READY)
        qp[k] += h
        qm[k] -= h
        fd = (fs.evaluate(arm, qp, "panda_link4:0,0,0.05")["s"]
              - fs.evaluate(arm, qm, "panda_link4:0,0,0.05")["s"]) / (2 * h)
        assert abs(r["grad_s"][k] - fd) <= 1e-6 * max(1.0, abs(fd)), (k, r["grad_s"][k], fd)
    with pytest.raises(ValueError, match="panda_link99"):
        fs.evaluate(arm, PANDA_READY, "panda_link99:0,0,0")
    with pytest.raises(ValueError, match="force"):
        fs.evaluate(arm, PANDA_READY, "panda_link4:0,0,0", force=[0, 0, 0])
