"""simulate() against `forcesweep simulate`: the trajectory of trajectory.csv, the summary of summary.json."""

import json

import numpy as np
import pytest

import forcesweep as fs

# summary keys that record the run rather than its results
RUN_KEYS = ("command", "elapsed_s", "steps_per_s")


def read_csv(path):
    lines = path.read_text().strip().split("\n")
    header = lines[0].split(",")
    return header, [line.split(",") for line in lines[1:]]


def assert_is_the_csv(run, path, n):
    """Every value of the run, written as trajectory.csv writes it (t in full, the rest with 13 significant
    digits), is the text of the CSV."""
    header, rows = read_csv(path)
    want_header = (["t"] + [f"q{i}" for i in range(1, n + 1)] + [f"qd{i}" for i in range(1, n + 1)]
                   + ["x", "y", "ex", "ey", "e_norm", "s"] + [f"tau{i}" for i in range(1, n + 1)])
    assert header == want_header
    cols = np.column_stack([run["t"], run["q"], run["qd"], run["x"], run["e"], run["e_norm"],
                            run["s"], run["tau"]])
    assert cols.shape == (len(rows), len(header))
    csv = np.array([[float(v) for v in row] for row in rows])
    assert np.array_equal(cols[:, 0], csv[:, 0])
    rounded = np.array([[float(f"{v:.12e}") for v in row] for row in cols[:, 1:]])
    assert np.array_equal(rounded, csv[:, 1:])


def summary_without_run(summary):
    return {k: v for k, v in summary.items() if k not in RUN_KEYS}


def test_paper_hold_equals_the_cli_run(cli, tmp_path):
    out = tmp_path / "hold"
    cli("simulate", "--scenario", "paper-hold", "--no-png", "--out", out)
    run = fs.simulate(fs.scenario("paper-hold"))
    assert run["t"].shape == (5001,) and run["q"].shape == (5001, 4) and run["x"].shape == (5001, 2)
    assert_is_the_csv(run, out / "trajectory.csv", 4)
    cli_summary = json.loads((out / "summary.json").read_text())
    assert summary_without_run(run["summary"]) == summary_without_run(cli_summary)
    # the paper's numbers (README): the sample at t_b = 3.5 s and at the end
    tb, end = [s for s in run["summary"]["samples"] if s["t"] in (3.5, 5.0)]
    assert round(tb["e_norm"], 6) == 0.018215 and round(tb["s"], 5) == 0.30894
    assert round(end["e_norm"], 6) == 0.011781 and round(end["s"], 5) == 0.13954
    assert run["summary"]["diverged"] is None
    # the same run from the config.toml the CLI wrote beside it, logged every 10th step
    every = tmp_path / "every"
    cli("simulate", "--config", out / "config.toml", "--every", "10", "--no-png", "--out", every)
    again = fs.simulate(out / "config.toml", every=10)
    assert again["t"].shape == (501,)
    assert_is_the_csv(again, every / "trajectory.csv", 4)
    assert np.array_equal(again["q"], run["q"][::10])


def test_a_dict_config_is_the_toml_file(tmp_path):
    cfg = fs.scenario("paper-line")
    cfg["duration"] = 0.5
    cfg["arm"] = fs.Arm.paper()
    toml = tmp_path / "line.toml"
    toml.write_text(
        'arm = "paper"\nduration = 0.5\n[initial]\nq_free = [2.2, -1.2]\nbranch = "minus"\n'
        '[trajectory]\nkind = "line"\nfrom = [0.0, 2.2]\nto = [1.0, 2.2]\nstart = 0.5\naccel = 2.0\n'
        'vmax = 0.5\n[[forces]]\nat = "2:1.0"\nforce = [50.0, -86.6]\non = 0.2\n'
        '[[gain]]\nt = 0.0\nkg = -20.0\n'
    )
    a, b = fs.simulate(cfg), fs.simulate(str(toml))
    for key in ("t", "q", "qd", "x", "e", "e_norm", "s", "tau"):
        assert np.array_equal(a[key], b[key]), key
    assert a["summary"]["input"] == b["summary"]["input"]


def test_bad_configs_raise_value_error_with_the_cli_message(cli_error, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("duration = 1.0\ncolour = 3\n")
    for path in (bad, tmp_path / "missing.toml"):
        want = cli_error("simulate", "--config", path, "--no-png", "--out", tmp_path / "x")
        with pytest.raises(ValueError) as e:
            fs.simulate(path)
        assert str(e.value) == want
    unreachable = fs.scenario("paper-hold")
    unreachable["trajectory"]["point"] = [0.0, 9.0]
    with pytest.raises(ValueError, match="out of reach"):
        fs.simulate(unreachable)
    with pytest.raises(ValueError, match="colour"):
        fs.simulate(fs.scenario("paper-hold") | {"colour": 3})
    with pytest.raises(ValueError, match="scenario"):
        fs.scenario("paper-jump")
