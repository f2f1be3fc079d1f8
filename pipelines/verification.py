"""The paper's verification (Fig. 7): sigmoid kinematics -> RNEA torques -> ABA -> Table 2.

The kinematics are built exactly as the paper's section "Model Verification" says: a time vector
of 4300 samples over 10.37 s; 150 samples at 0, the sigmoid of eq. 9 (a = 1.2, b = 1, c = 5) at
the time samples in between, 150 samples at 1; a smoothing spline (p = 0.99) through all of it;
then the signal is normalised to each joint's range, its minimum at the initial pose and its
maximum at the lateral pinch posture ("Inputs of the torque equations"). Because a = 1.2 exceeds
the end level 1, the smoothed signal peaks near t = 9.8 s and settles back: the expected end
point is 83 % of the way to the pinch posture. All parameters are in verification.toml.
"""

from __future__ import annotations

import time as clock
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from handdyn.dynamics import SimulationResult, inverse_dynamics, joint_derivatives, simulate
from handdyn.errors import InputError
from handdyn.files import check_output_dir
from handdyn.hand import Hand
from handdyn.metrics import JointMetrics, compare, write_metrics_csv
from handdyn.plots import plot_expected_vs_obtained, plot_torques, save_figure
from handdyn.report import image, paragraph, table, write_report
from handdyn.signals import SmoothingSpline, sigmoid
from handdyn.timeseries import TimeSeries

CONFIG_NAME = "verification.toml"


def load_config(path: str | Path | None = None) -> dict:
    """The verification parameters (the packaged verification.toml unless ``path`` is given)."""
    if path is None:
        return tomllib.loads(resources.files("pipelines").joinpath(CONFIG_NAME).read_text())
    path = Path(path)
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputError("no such file", path=str(path)) from None
    except tomllib.TOMLDecodeError as error:
        raise InputError(f"not valid TOML ({error})", path=str(path)) from None


def sigmoid_signal(kinematics: dict) -> tuple[np.ndarray, np.ndarray]:
    """Time [s] and the smoothed, unnormalised sigmoid signal of the paper's verification."""
    n = int(kinematics["samples"])
    plateau = int(kinematics["plateau_samples"])
    if n <= 2 * plateau + 1:
        raise InputError(f"samples ({n}) must exceed 2 * plateau_samples + 1", field="samples")
    time = np.linspace(0.0, float(kinematics["duration_s"]), n)
    raw = np.empty(n)
    raw[:plateau] = kinematics["start_level"]
    raw[n - plateau:] = kinematics["end_level"]
    raw[plateau:n - plateau] = sigmoid(
        time[plateau:n - plateau], kinematics["amplitude"], kinematics["steepness"], kinematics["shift_s"]
    )
    return time, SmoothingSpline(time, raw, kinematics["smoothing_p"])(time)


def normalise(signal: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Map the signal's [min, max] onto [start, end] for every joint: shape (N, len(start))."""
    unit = (signal - signal.min()) / (signal.max() - signal.min())
    return start + np.outer(unit, end - start)


def expected_kinematics(hand: Hand, kinematics: dict) -> TimeSeries:
    """The expected joint angles of the verification, in [rad]."""
    time, signal = sigmoid_signal(kinematics)
    q = normalise(signal, hand.posture(kinematics["from_posture"]), hand.posture(kinematics["to_posture"]))
    return TimeSeries(time, q, hand.joint_names, "rad")


@dataclass(frozen=True)
class VerificationResult:
    expected: TimeSeries
    torques: TimeSeries
    simulation: SimulationResult
    metrics: list[JointMetrics]
    seconds: dict[str, float]


def run_verification(hand: Hand, config: dict | None = None) -> VerificationResult:
    """Run the verification in memory; nothing is written."""
    config = config or load_config()
    dyn = config["dynamics"]
    seconds = {}
    start = clock.perf_counter()
    expected = expected_kinematics(hand, config["kinematics"])
    seconds["kinematics"] = clock.perf_counter() - start

    start = clock.perf_counter()
    torques = inverse_dynamics(hand, expected.time, expected, gravity=dyn["gravity"], derivatives=dyn["derivatives"])
    seconds["inverse dynamics (RNEA)"] = clock.perf_counter() - start

    q0 = expected.values[0]
    # The smoothed signal is not exactly at rest at t = 0: start in the expected initial state.
    v0 = joint_derivatives(expected.time, expected.values, dyn["derivatives"])[0][0]
    start = clock.perf_counter()
    simulation = simulate(
        hand, torques.time, torques, q0, v0, gravity=dyn["gravity"], integrator=dyn["integrator"],
        interpolation=dyn["interpolation"], substeps=dyn["substeps"],
    )
    seconds["forward simulation (ABA)"] = clock.perf_counter() - start
    return VerificationResult(expected, torques, simulation, compare(expected, simulation.q), seconds)


def _table2_rows(result: VerificationResult, paper: dict) -> list[list[str]]:
    rows = []
    for m in result.metrics:
        paper_diff, paper_r = paper.get(m.joint, (float("nan"), float("nan")))
        rows.append([
            m.joint, f"{paper_diff:g}", f"{m.endpoint_difference_percent:.2e}",
            f"{paper_r:.4f}", f"{m.r:.6f}", f"{np.degrees(m.expected_final_rad):.2f}",
            f"{np.degrees(m.obtained_final_rad):.2f}",
        ])
    return rows


def write_outputs(result: VerificationResult, hand: Hand, config: dict, out: Path) -> list[Path]:
    """Write the design §3 files of ``handdyn verify`` into ``out`` (each file atomically)."""
    out.mkdir(parents=True, exist_ok=True)
    result.expected.write_csv(out / "expected.csv")
    result.torques.write_csv(out / "torques.csv")
    result.simulation.q.write_csv(out / "simulated.csv")
    write_metrics_csv(result.metrics, out / "metrics.csv")
    save_figure(
        plot_expected_vs_obtained(result.expected, result.simulation.q, hand.digits,
                                  "Verification: expected (solid) vs simulated (dashed), cf. the paper's Fig. 12"),
        out / "angles.png",
    )
    save_figure(plot_torques(result.torques, hand.digits, "RNEA joint torques of the verification"),
                out / "torques.png")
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
            ("Joint angles", [image("angles.png", "expected vs simulated angles")]),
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
                    "The expected kinematics follow the paper's recipe literally (eq. 9 with a = 1.2 "
                    "and plateaus at 0 and 1, smoothing spline p = 0.99, min-max normalisation to "
                    "the initial and pinch postures), so they peak at the pinch posture near 9.8 s "
                    "and end 83 % of the way there.", "note"),
            ]),
        ],
    )
    return [out / n for n in ("expected.csv", "torques.csv", "simulated.csv", "metrics.csv",
                              "angles.png", "torques.png", "report.html")]


def verify(hand: Hand, out: str | Path, overwrite: bool = False, config_path: str | Path | None = None):
    """``handdyn verify``: check the output folder, run, write. Returns (result, files)."""
    out = check_output_dir(out, overwrite)
    config = load_config(config_path)
    result = run_verification(hand, config)
    return result, write_outputs(result, hand, config, out)
