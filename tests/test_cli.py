"""The command line: round trips, and bad input ends in one line, exit code 2, no output file.
In-process (only the exit code and the output matter), but for the entry points themselves."""

import contextlib
import io
import json
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from paper_values import JOINTS

from handdyn.cli import main


def run(*args):
    """``handdyn ARGS`` in this process: its exit code and what it printed."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in args])
        except SystemExit as stop:  # argparse's --help and usage errors
            code = stop.code if isinstance(stop.code, int) else 2
    return SimpleNamespace(returncode=code, stdout=out.getvalue(), stderr=err.getvalue())


def write_kinematics(path, n=300, joints=JOINTS):
    t = np.linspace(0, 1.0, n)
    s = t / t[-1]
    profile = 10 * s**3 - 15 * s**4 + 6 * s**5
    lines = ["time," + ",".join(joints)]
    lines += [f"{ti:.12g}," + ",".join(f"{0.8 * p:.12g}" for _ in joints) for ti, p in zip(t, profile)]
    path.write_text("\n".join(lines) + "\n")
    return t, 0.8 * profile


def test_torques_then_simulate_returns_the_kinematics(tmp_path):
    t, profile = write_kinematics(tmp_path / "kin.csv")
    done = run("torques", tmp_path / "kin.csv", "--out", tmp_path / "tau.csv")
    assert done.returncode == 0, done.stderr
    done = run("simulate", tmp_path / "tau.csv", "--out", tmp_path / "sim.csv")
    assert done.returncode == 0, done.stderr
    assert "auto integrator" in done.stdout and "estimated error" in done.stdout
    sim = np.loadtxt(tmp_path / "sim.csv", delimiter=",", skiprows=1)
    header = (tmp_path / "sim.csv").read_text().splitlines()[0].split(",")
    assert header == ["time"] + JOINTS
    assert np.abs(sim[:, 1:] - profile[:, None]).max() < 1e-4  # the default tolerance
    done = run("simulate", tmp_path / "tau.csv", "--out", tmp_path / "fine.csv", "--tolerance", "1e-8")
    assert done.returncode == 0, done.stderr
    fine = np.loadtxt(tmp_path / "fine.csv", delimiter=",", skiprows=1)
    assert np.abs(fine[:, 1:] - profile[:, None]).max() < 1e-7


def test_a_subset_of_joints_is_accepted_and_the_rest_held_at_zero(tmp_path):
    write_kinematics(tmp_path / "kin.csv", joints=["index_mcp", "index_pip"])
    assert run("torques", tmp_path / "kin.csv", "--out", tmp_path / "tau.csv").returncode == 0
    tau = np.loadtxt(tmp_path / "tau.csv", delimiter=",", skiprows=1)
    assert tau.shape[1] == 16
    assert np.abs(tau[:, 1:4]).max() == 0  # the thumb does not move and feels nothing
    assert np.abs(tau[:, 4]).max() > 0


def test_simulate_from_a_posture(tmp_path):
    (tmp_path / "tau.csv").write_text("time,index_mcp\n0,0\n0.5,0\n1,0\n")
    done = run("simulate", tmp_path / "tau.csv", "--out", tmp_path / "sim.csv", "--q0", "lateral_pinch")
    assert done.returncode == 0, done.stderr
    last = np.loadtxt(tmp_path / "sim.csv", delimiter=",", skiprows=1)[-1, 1:]
    assert last == pytest.approx(np.radians([12.6, 21.0, 9.2] + [68.8, 68.8, 57.3] * 4))


BAD_KINEMATICS = {
    "missing file": (None, "no such file"),
    "wrong first column": ("t,index_mcp\n0,0\n", "expected 'time'"),
    "unknown joint": ("time,index_mcp,pinky_mcp\n" + "".join(f"{k},0,0\n" for k in range(10)), "unknown column 'pinky_mcp'"),
    "non-monotonic time": ("time,index_mcp\n" + "".join(f"{t},0\n" for t in [0, 1, 2, 1.5, 3, 4, 5, 6]),
                           "line 5: time goes back"),
    "duplicated time": ("time,index_mcp\n" + "".join(f"{t},0\n" for t in [0, 1, 2, 2, 3, 4, 5, 6]), "line 5: time repeats"),
    "NaN": ("time,index_mcp\n" + "".join(f"{k},{'nan' if k == 4 else 0}\n" for k in range(10)), "field 'index_mcp': line 6"),
    "text cell": ("time,index_mcp\n" + "".join(f"{k},{'abc' if k == 2 else 0}\n" for k in range(10)), "'abc' is not a number"),
    "too few samples": ("time,index_mcp\n0,0\n1,0\n2,0\n", "expected at least 6"),
    "ragged row": ("time,index_mcp\n0,0\n1,0,3\n", "line 3 has 3 cells"),
    "empty file": ("", "empty file"),
    "binary": (b"\xff\xfe\x00\x01garbage", "not a text CSV"),
}


@pytest.mark.parametrize("case", list(BAD_KINEMATICS))
def test_bad_kinematics_give_one_line_exit_2_and_no_output(tmp_path, case):
    content, message = BAD_KINEMATICS[case]
    source = tmp_path / "kin.csv"
    if isinstance(content, bytes):
        source.write_bytes(content)
    elif content is not None:
        source.write_text(content)
    out = tmp_path / "tau.csv"
    done = run("torques", source, "--out", out)
    assert done.returncode == 2
    assert done.stdout == ""
    assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr
    assert message in done.stderr and str(source) in done.stderr
    assert list(tmp_path.iterdir()) == ([source] if content is not None else [])


def test_an_existing_output_is_not_overwritten_without_force(tmp_path):
    write_kinematics(tmp_path / "kin.csv")
    (tmp_path / "tau.csv").write_text("precious\n")
    done = run("torques", tmp_path / "kin.csv", "--out", tmp_path / "tau.csv")
    assert done.returncode == 2 and "--force" in done.stderr
    assert (tmp_path / "tau.csv").read_text() == "precious\n"
    assert run("torques", tmp_path / "kin.csv", "--out", tmp_path / "tau.csv", "--force").returncode == 0


def test_bad_initial_state_and_bad_urdf(tmp_path):
    (tmp_path / "tau.csv").write_text("time,index_mcp\n0,0\n1,0\n")
    done = run("simulate", tmp_path / "tau.csv", "--out", tmp_path / "sim.csv", "--q0", "1,2,3")
    assert done.returncode == 2 and "expected a posture" in done.stderr
    done = run("--urdf", tmp_path / "nope.urdf", "info")
    assert done.returncode == 2 and "nope.urdf: no such file" in done.stderr
    (tmp_path / "broken.urdf").write_text("<robot name='x'><link name='a'>")
    done = run("--urdf", tmp_path / "broken.urdf", "info")
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert not (tmp_path / "sim.csv").exists()


def test_info_lists_joints_limits_masses_and_inertias():
    done = run("info", "--json")
    assert done.returncode == 0, done.stderr
    info = json.loads(done.stdout)
    assert [j["joint"] for j in info["joints"]] == JOINTS
    assert info["total_mass_kg"] == pytest.approx(0.3616)
    index_proximal = info["joints"][3]
    assert index_proximal["segment"] == "index_proximal" and index_proximal["mass_kg"] == pytest.approx(0.0425)
    assert index_proximal["upper_rad"] == pytest.approx(np.pi / 2)  # SI, as every file and key
    table = run("info").stdout
    assert "thumb_tmc" in table and "42.5" in table


def test_version_from_the_command_and_the_package():
    from pathlib import Path

    import handdyn

    for command in ([str(Path(sys.executable).parent / "handdyn")], [sys.executable, "-m", "handdyn"]):
        done = subprocess.run([*command, "--version"], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        assert done.stdout.startswith(f"handdyn {handdyn.__version__} (Pinocchio ")
    from importlib.metadata import version

    assert handdyn.__version__ == version("handdyn")



def test_torques_then_simulate_from_the_kinematics_state_reproduces_the_motion(tmp_path):
    """A motion that starts away from q = 0 and moving: the torque file alone does not hold that
    state; --initial-from takes it from the kinematics (torques prints the command)."""
    import handdyn

    hand = handdyn.load_hand()
    t = np.linspace(0.0, 1.0, 501)
    pinch = hand.posture("lateral_pinch")
    q = pinch * (0.6 + 0.3 * np.sin(2 * np.pi * t))[:, None]  # from 60 % of the pinch, moving at once
    handdyn.TimeSeries(t, q, hand.joint_names, "rad").write_csv(tmp_path / "kin.csv")
    done = run("torques", tmp_path / "kin.csv", "--out", tmp_path / "tau.csv")
    assert done.returncode == 0 and f"--initial-from {tmp_path / 'kin.csv'}" in done.stdout, done.stdout
    assert run("simulate", tmp_path / "tau.csv", "--out", tmp_path / "back.csv",
               "--initial-from", tmp_path / "kin.csv").returncode == 0
    back = np.loadtxt(tmp_path / "back.csv", delimiter=",", skiprows=1)[:, 1:]
    assert np.abs(back - q).max() < 1e-4
    assert run("simulate", tmp_path / "tau.csv", "--out", tmp_path / "rest.csv").returncode == 0
    rest = np.loadtxt(tmp_path / "rest.csv", delimiter=",", skiprows=1)[:, 1:]
    assert np.abs(rest - q).max() > 0.5  # from q = 0 at rest it is another motion
    both = run("simulate", tmp_path / "tau.csv", "--out", tmp_path / "x.csv", "--initial-from", tmp_path / "kin.csv",
               "--q0", "lateral_pinch")
    assert both.returncode == 2 and "leave out --q0 and --v0" in both.stderr


def test_model_options_after_the_command_negative_values_and_examples(tmp_path):
    before = run("--model", "tmc2", "info", "--json")
    after = run("info", "--json", "--model", "tmc2")
    assert before.returncode == after.returncode == 0 and before.stdout == after.stdout
    assert json.loads(after.stdout)["nq"] == 16
    (tmp_path / "tau.csv").write_text("time,index_mcp\n0,0\n0.5,0\n1,0\n")
    done = run("simulate", tmp_path / "tau.csv", "--out", tmp_path / "sim.csv", "--q0", "-0.1" + ",0" * 14)
    assert done.returncode == 0, done.stderr
    assert np.loadtxt(tmp_path / "sim.csv", delimiter=",", skiprows=1)[0, 1] == pytest.approx(-0.1)
    helped = run("simulate", "--help")
    assert "examples:" in helped.stdout and "--initial-from ik_angles.csv" in helped.stdout
