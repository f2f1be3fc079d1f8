"""Nonsense on the command line is refused on one line with exit code 2, before anything is
written (issue 15, point 9). In-process: only the exit code and the output matter here."""

from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT

import handdyn
from handdyn.cli import main
from handdyn.pipelines.verification import expected_kinematics, load_config


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("refusals")
    hand = handdyn.load_hand()
    kinematics = expected_kinematics(hand, load_config().kinematics)
    handdyn.inverse_dynamics(hand, kinematics.time, kinematics).write_csv(folder / "torques.csv")
    t = np.linspace(0.0, 1.0, 101)
    s = 10 * t**3 - 15 * t**4 + 6 * t**5
    degrees = handdyn.TimeSeries(t, np.outer(s, np.degrees(hand.posture("lateral_pinch"))), hand.joint_names, "deg")
    degrees.write_csv(folder / "degrees.csv")
    # A pinch-like torque of 0.3 N m written in N mm.
    handdyn.TimeSeries(t, np.full((t.size, 15), 300.0), hand.joint_names, "N mm").write_csv(folder / "newton_mm.csv")
    # The marker angles as handdyn angles and validate write them: the TMC named apart.
    marker = ["thumb_tmc_marker", "thumb_mcp", "thumb_ip", "index_mcp", "index_pip", "index_dip"]
    handdyn.TimeSeries(t, np.outer(s, [-1.3, 0.2, 0.1, 0.6, 0.7, 0.5]), marker, "rad").write_csv(folder / "marker.csv")
    (folder / "existing.csv").write_text("keep me\n")
    sample = (ROOT / "data" / "subject1.csv").read_text().splitlines()
    (folder / "three_frames.csv").write_text("\n".join(sample[:7 + 3]) + "\n")  # a Motive header, 3 frames
    (folder / "a_folder").mkdir()
    (folder / "bad.urdf").write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'>"
                                     "<parent link='a'/><child link='b'/></joint><link name='b'/></robot>")
    return folder


DATA = str(ROOT / "data")
CASES = {
    "fps not above 0": (["view", "--posture", "lateral_pinch", "--html", "{f}/o.html", "--fps", "0"],
                        "argument --fps: expected > 0, got 0"),
    "a stride too coarse to follow the torques": (
        ["simulate", "{f}/torques.csv", "--out", "{f}/o.csv", "--stride", "400"], "the fixed step of 400 sample "
        "intervals is too coarse"),
    "no jobs": (["validate", DATA, "--out", "{f}/o", "--jobs", "0"], "argument --jobs: expected >= 1, got 0"),
    "a negative gap": (["validate", DATA, "--out", "{f}/o", "--max-gap", "-1"], "argument --max-gap: expected >= 0"),
    "resume and force": (["validate", DATA, "--out", "{f}/o", "--resume", "--force"],
                         "--resume keeps finished results and --force redoes them"),
    "substeps with the adaptive integrator": (
        ["simulate", "{f}/torques.csv", "--out", "{f}/o.csv", "--integrator", "adaptive", "--substeps", "2"],
        "they need integrator 'rk4', not 'adaptive'"),
    "angles in degrees": (["torques", "{f}/degrees.csv", "--out", "{f}/o.csv"], "look like degrees (expected rad)"),
    "an initial posture in degrees": (["simulate", "{f}/torques.csv", "--out", "{f}/o.csv", "--q0",
                                       "index_mcp=68.8"], "--q0: index_mcp reaches 68.8 rad"),
    "a body mass in grams": (["scale", DATA + "/subject1.csv", "--out", "{f}/o.urdf", "--body-mass", "70000"],
                             "argument --body-mass: expected in [20, 200] kg"),
    "a marker TMC angle taken for the model's": (["torques", "{f}/marker.csv", "--out", "{f}/o.csv"],
                                                "column 'thumb_tmc_marker' is the TMC angle as the markers give it"),
    "torques in N mm": (["simulate", "{f}/newton_mm.csv", "--out", "{f}/o.csv"], "look like N mm (expected N m)"),
    "a missing input before an existing output": (["simulate", "{f}/missing.csv", "--out", "{f}/existing.csv"],
                                                  "missing.csv: no such file"),
    "a folder for a file": (["simulate", "{f}/a_folder", "--out", "{f}/o.csv"], "a_folder: is a folder, expected a file"),
    "a file for a folder": (["validate", "{f}/existing.csv", "--out", "{f}/o"],
                            "existing.csv: is a file, expected a folder of recordings"),
    "a folder for an output file": (["simulate", "{f}/torques.csv", "--out", "{f}/a_folder", "--force"],
                                    "a_folder: is a folder, expected a file path"),
    "too few frames to smooth the angles": (["angles", "{f}/three_frames.csv", "--out", "{f}/o.csv"],
                                            "three_frames.csv: 3 frames: the smoothing and the derivatives of the "
                                            "angles need at least 6"),
    "too few frames for the spline of the markers": (["ik", "{f}/three_frames.csv", "--out", "{f}/o.csv",
                                                      "--smoothing-hz", "0"],
                                                     "three_frames.csv: 3 frames: the smoothing spline needs at "
                                                     "least 5 (--no-smoothing"),
    "smoothing and no smoothing": (["ik", "{f}/three_frames.csv", "--out", "{f}/o.csv", "--smoothing-hz", "4",
                                    "--no-smoothing"], "--no-smoothing fits the raw markers and --smoothing-hz"),
    "a negative marker cut-off": (["ik", "{f}/three_frames.csv", "--out", "{f}/o.csv", "--smoothing-hz", "-1"],
                                  "--smoothing-hz -1: expected a cut-off >= 0 Hz"),
    "urdfdom's messages folded into the line": (["--urdf", "{f}/bad.urdf", "info"],
                                                "not a URDF Pinocchio can load (Joint [j] is of type REVOLUTE but it "
                                                "does not specify limits)"),
}


@pytest.mark.parametrize("case", CASES)
def test_refused_on_one_line_with_exit_2(files, case, capfd):
    argv, message = CASES[case]
    before = {p.name: p.stat().st_mtime_ns for p in Path(files).iterdir()}
    with pytest.raises(SystemExit) as raised:
        raise SystemExit(main([a.format(f=files) for a in argv]))
    out, err = capfd.readouterr()
    assert raised.value.code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], err
    assert "Traceback" not in err and out == ""
    assert {p.name: p.stat().st_mtime_ns for p in Path(files).iterdir()} == before  # nothing written or touched
    assert (Path(files) / "existing.csv").read_text() == "keep me\n"
