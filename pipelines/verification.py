"""The paper's verification (Fig. 7): sigmoid kinematics -> RNEA torques -> ABA -> Table 2.

The kinematics follow the paper's section "Model Verification": a time vector of 4300 samples
over 10.37 s; flat segments of 150 samples at the start level 0 and the end level 1 and the
sigmoid of eq. 9 (b = 1, c = 5) between them; a smoothing spline (p = 0.99) through all of it;
then the signal is normalised to each joint's range, its minimum at the initial pose and its
maximum at the lateral pinch posture ("Inputs of the torque equations").

How the flat segments and the sigmoid meet is left open by the text; verification.toml keeps
three readings, and ``reading`` chooses one:

- ``flat_ends`` (default): the logistic scaled so that it meets both flat segments without a
  jump. It is the reading that agrees with every statement of the paper: "a sigmoid function with
  horizontal beginning and end segments", Fig. 9's monotone S-curves, Fig. 10's hand reaching the
  lateral pinch posture (the normalisation's end point), the 4300 points over 10.37 s, and
  end-point differences of a few % on every joint (a motion that ends at rest ends where its
  torques took it; one that is still moving at the end would make the end-point metric a
  measure of lag). Its amplitude (1.2) is immaterial: the scaling removes it.
- ``literal``: 1.2 times the logistic between flat segments at 0 and 1, word for word; it
  overshoots the end level, so the smoothed signal peaks near 9.8 s and ends at 83 % of the way.
- ``logistic``: the plain logistic over the whole 10.37 s, no flat segments; it starts moving.
"""

from __future__ import annotations

import time as clock
from pathlib import Path

import numpy as np

from handdyn.dynamics import joint_derivatives
from handdyn.errors import InputError
from handdyn.files import check_output_dir
from handdyn.hand import Hand
from handdyn.plots import plot_expected_vs_obtained, plot_torques, save_figure
from handdyn.report import image, link, paragraph, table, write_report
from handdyn.viewer import animation_html
from handdyn.signals import SmoothingSpline, normalise_to_range, sigmoid
from handdyn.timeseries import TimeSeries
from pipelines.common import DynamicsRun, load_toml, run_dynamics, write_dynamics_files

CONFIG_NAME = "verification.toml"


def load_config(path: str | Path | None = None) -> dict:
    """The verification parameters (the packaged verification.toml unless ``path`` is given)."""
    return load_toml(CONFIG_NAME, path)


def reading_of(kinematics: dict) -> tuple[str, dict]:
    """The name and parameters of the configured reading of the paper's recipe."""
    name = kinematics["reading"]
    readings = kinematics.get("readings", {})
    if name not in readings:
        raise InputError(f"unknown reading '{name}': expected one of {', '.join(readings)}", field="kinematics.reading")
    return name, readings[name]


def sigmoid_signal(kinematics: dict) -> tuple[np.ndarray, np.ndarray]:
    """Time [s] and the smoothed, unnormalised sigmoid signal of the paper's verification, in the
    configured reading (module docstring)."""
    _, reading = reading_of(kinematics)
    n = int(kinematics["samples"])
    plateau = int(reading["plateau_samples"])
    if plateau < 0 or n <= 2 * plateau + 1 or n < 10:
        raise InputError(f"samples ({n}) must be at least 10 and exceed 2 * plateau_samples ({plateau}) + 1",
                         field="samples")
    if not float(kinematics["duration_s"]) > 0:
        raise InputError(f"duration must be positive, got {kinematics['duration_s']}", field="duration_s")
    time = np.linspace(0.0, float(kinematics["duration_s"]), n)
    start, end = float(kinematics["start_level"]), float(kinematics["end_level"])
    curve = sigmoid(time, reading["amplitude"], kinematics["steepness"], kinematics["shift_s"])
    if reading["append"] and plateau > 0:
        # The flat segments lengthen the signal at the same spacing; the logistic keeps its clock.
        if reading["meet_plateaus"]:
            curve = start + (curve - curve[0]) / (curve[-1] - curve[0]) * (end - start)
        raw = np.concatenate([np.full(plateau, start), curve, np.full(plateau, end)])
        time = np.arange(raw.size) * (time[1] - time[0])
        return time, SmoothingSpline(time, raw, kinematics["smoothing_p"])(time)
    middle = slice(plateau, n - plateau)
    if reading["meet_plateaus"] and plateau > 0:
        # The value at the last start-level sample maps to the start level, the value at the first
        # end-level sample to the end level: the joined signal is continuous.
        low, high = curve[plateau - 1], curve[n - plateau]
        curve = start + (curve - low) / (high - low) * (end - start)
    raw = np.empty(n)
    raw[:plateau] = start
    raw[n - plateau:] = end
    raw[middle] = curve[middle]
    return time, SmoothingSpline(time, raw, kinematics["smoothing_p"])(time)


def expected_kinematics(hand: Hand, kinematics: dict) -> TimeSeries:
    """The expected joint angles of the verification, in [rad]: the signal's range mapped onto
    each joint's range from the ``from_posture`` to the ``to_posture``."""
    time, signal = sigmoid_signal(kinematics)
    start, end = hand.posture(kinematics["from_posture"]), hand.posture(kinematics["to_posture"])
    q = normalise_to_range(np.repeat(signal[:, None], hand.nq, axis=1), start, end)
    return TimeSeries(time, q, hand.joint_names, "rad")


def run_verification(hand: Hand, config: dict | None = None) -> DynamicsRun:
    """Run the verification in memory; nothing is written."""
    config = config or load_config()
    dynamics = config["dynamics"]
    start = clock.perf_counter()
    expected = expected_kinematics(hand, config["kinematics"])
    kinematics_seconds = clock.perf_counter() - start
    # The smoothed signal is not exactly at rest at t = 0: start in the expected initial state.
    v0 = joint_derivatives(expected.time, expected.values, dynamics["derivatives"])[0][0]
    run = run_dynamics(hand, expected, dynamics, v0)
    run.seconds["kinematics"] = kinematics_seconds
    return run


def _table2_rows(result: DynamicsRun, paper: dict) -> list[list[str]]:
    rows = []
    for m in result.metrics:
        paper_diff, paper_r = paper.get(m.joint, (float("nan"), float("nan")))
        rows.append([
            m.joint, f"{paper_diff:g}", f"{m.endpoint_difference_percent:.2e}",
            f"{paper_r:.4f}", f"{m.r:.6f}", f"{np.degrees(m.expected_final_rad):.2f}",
            f"{np.degrees(m.obtained_final_rad):.2f}",
        ])
    return rows


def write_outputs(result: DynamicsRun, hand: Hand, config: dict, out: Path) -> list[Path]:
    """Write the design §3 files of ``handdyn verify`` into ``out`` (each file atomically)."""
    files = write_dynamics_files(result, out)
    save_figure(
        plot_expected_vs_obtained(result.expected, result.simulation.q, hand.digits,
                                  "Verification: expected (solid) vs simulated (dashed), cf. the paper's Fig. 12"),
        out / "angles.png",
    )
    save_figure(plot_torques(result.torques, hand.digits, "RNEA joint torques of the verification"),
                out / "torques.png")
    animation_html(hand, result.expected.time, result.expected, out / "animation.html",
                   overlay=result.simulation.q, title="handdyn verification: expected (solid) vs simulated (translucent)")
    paper = config.get("paper", {}).get("table2", {})
    diffs = [m.endpoint_difference_percent for m in result.metrics]
    rs = [m.r for m in result.metrics]
    sim = result.simulation
    write_report(
        out / "report.html",
        "handdyn verification of the lateral pinch model",
        [
            ("Table 2: the paper beside handdyn", [
                paragraph(
                    f"End-point difference: paper mean 1.90 %, max 7.21 %; handdyn mean "
                    f"{np.mean(diffs):.2e} %, max {np.max(diffs):.2e} %. Correlation: paper "
                    f"0.9976-1.0000; handdyn {np.min(rs):.6f}-{np.max(rs):.6f}."
                ),
                table(
                    ["joint", "paper diff. [%]", "handdyn diff. [%]", "paper r", "handdyn r",
                     "expected final [deg]", "simulated final [deg]"],
                    _table2_rows(result, paper),
                ),
            ]),
            ("Joint angles", [
                image("angles.png", "expected vs simulated angles"),
                link("animation.html", "3D animation: expected (opaque) and simulated (translucent) hands"),
            ]),
            ("Joint torques", [image("torques.png", "RNEA torques")]),
            ("Run", [
                table(["step", "seconds"], [[k, f"{v:.3f}"] for k, v in result.seconds.items()]),
                paragraph(
                    f"{len(result.expected)} samples over {result.expected.time[-1]:.2f} s; integrator "
                    f"{sim.integrator} with {sim.interpolation} torque interpolation, "
                    f"{sim.evaluations} ABA evaluations; gravity "
                    f"{'on' if config['dynamics']['gravity'] else 'off'}."
                ),
                paragraph(
                    f"Reading of the paper's recipe that ran: {reading_of(config['kinematics'])[0]}, "
                    f"{reading_of(config['kinematics'])[1]['description']}. Then a smoothing spline "
                    "p = 0.99 and min-max normalisation to the initial and pinch postures "
                    "(pipelines/verification.py explains the readings).", "note"),
            ]),
        ],
    )
    return files + [out / n for n in ("angles.png", "torques.png", "animation.html", "report.html")]


def verify(hand: Hand, out: str | Path, overwrite: bool = False, config_path: str | Path | None = None,
           posture: str | None = None):
    """``handdyn verify``: check the output folder, run, write. Returns (result, files).

    ``posture``: the posture the motion goes to instead of the configured one (lateral_pinch).
    """
    out = check_output_dir(out, overwrite)
    config = load_config(config_path)
    if posture is not None:
        hand.posture(posture)  # an unknown name is an error before anything runs
        config["kinematics"]["to_posture"] = posture
    result = run_verification(hand, config)
    return result, write_outputs(result, hand, config, out)
