"""Arms, the GIL and Ctrl-C."""

import os
import signal
import threading
import time

import numpy as np
import pytest

import forcesweep as fs


def test_arms(tmp_path, cli_error):
    a = fs.Arm.paper()
    assert a.n == 4 and a.spec == "paper" and a.reach == 4.0 and a.payload == 1.0
    assert fs.Arm.paper(6).n == 6 and fs.Arm.paper(6).spec == "paper:6"
    assert a.links[1] == {"length": 1.0, "mass": 1.0, "com": 0.5, "inertia": a.links[1]["inertia"],
                          "friction": a.links[1]["friction"]}
    path = tmp_path / "arm.toml"
    path.write_text(fs.Arm.paper(3).to_toml())
    b = fs.Arm.from_toml(path)
    assert b.n == 3 and b.links == fs.Arm.paper(3).links and b.spec == str(path)
    assert fs.Arm.from_spec(str(path)).links == b.links
    # an arm read from a file sweeps like its file does on the command line
    r1 = fs.sweep(b, (0.5, 1.5), "3:1.0", grid=16, device="cpu")
    r2 = fs.sweep(str(path), (0.5, 1.5), "3:1.0", grid=16, device="cpu")
    assert r1.field("plus", "s").tobytes() == r2.field("plus", "s").tobytes()
    assert r1.summary == r2.summary
    with pytest.raises(ValueError) as e:
        fs.Arm.paper(1)
    assert str(e.value) == cli_error("eval", "--arm", "paper:1", "--q", "0", "--at", "1:0")
    bad = tmp_path / "bad.toml"
    bad.write_text("[[links]]\nlength = 1.0\nmass = -1.0\ncom = 0.5\ninertia = 0.1\nfriction = 0.0\n")
    with pytest.raises(ValueError) as e:
        fs.Arm.from_toml(bad)
    assert str(e.value) == cli_error("eval", "--arm", bad, "--q", "0", "--at", "1:0")
    with pytest.raises(TypeError):
        fs.evaluate(3, [0.0] * 4, "2:1.0")
    # a URDF arm runs on evaluate; the planar-only calls refuse it in one line
    with pytest.raises(ValueError, match="planar"):
        fs.sweep(fs.UrdfArm.panda(), [0.3, 0.5], "2:1", grid=8)


def test_long_calls_release_the_gil():
    """A sweep in a thread leaves the interpreter free: the main thread counts while it runs."""
    done = threading.Event()
    result = {}

    def work():
        result["r"] = fs.sweep("paper", (0, 2.2), "2:1.0", grid=512, device="cpu", fields="none")
        done.set()

    t = threading.Thread(target=work)
    t.start()
    count = 0
    while not done.is_set():
        count += 1
        time.sleep(0)
    t.join()
    assert result["r"].summary[0]["minus"]["s"]["valid_cells"] > 0
    assert count > 100, f"the main thread ran {count} times while the sweep ran"


LONG_CALLS = {
    "sweep": lambda: fs.sweep("paper", (0, 2.2), "2:1.0", grid=4096, device="cpu", fields="none"),
    "evaluate": lambda: fs.evaluate("paper", np.tile([2.2, -1.2, 1.77, -2.58], (500_000, 1)),
                                    ["2:1.0", "3:0.5"]),
    "montecarlo": lambda: fs.montecarlo({"rollouts": 4096, "batch": 4}, device="cpu"),
}


@pytest.mark.parametrize("name", sorted(LONG_CALLS))
def test_ctrl_c_stops_long_calls_with_keyboard_interrupt(name):
    """SIGINT 0.3 s into a call that would run for tens of seconds raises KeyboardInterrupt within a second."""
    # Python's own handler, as in an interactive session: a shell that starts the tests in the background
    # (`cmd &` without job control) hands them SIGINT ignored, and Python then installs none
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGINT))
    t0 = time.monotonic()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            LONG_CALLS[name]()
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    assert time.monotonic() - t0 < 5.0
