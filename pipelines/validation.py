"""The paper's validation (Fig. 8, Tables 3 and 4) for a folder of recordings.

For each recording: read the markers (Motive CSV, C3D or TRC), find the paper's marker set, fill
short occlusion gaps, compute the six marker-derived joint angles (handdyn.marker_angles), smooth
them (smoothing spline p = 0.998 on a normalised abscissa), normalise every angle to the model's
range (initial pose -> lateral pinch; middle, ring and small fingers follow the index's
normalised pattern, as the paper applies the index kinematics to them), then RNEA torques, ABA
simulation from rest, and the paper's metrics. Recordings that fail are reported and skipped.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import json
import os
import sys
import time as clock
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from handdyn.dynamics import joint_derivatives
from handdyn.errors import HanddynError, InputError, printable
from handdyn.files import TEMP_PREFIX, atomic_output, atomic_write_text, claim_output_dir, inside, output_lock, spreadsheet_safe
from handdyn.hand import Hand
from handdyn.ik import ik_from_recording
from handdyn.marker_angles import MEASURED_JOINTS
from handdyn.markerset import DEFAULT_MAX_GAP, resolve_mapping
from handdyn.measure import Measurement, Smoothing, measure
from handdyn.metrics import JointMetrics
from handdyn.pipelines.common import DynamicsRun, load_toml, run_dynamics, write_dynamics_files
from handdyn.plausibility import Limits
from handdyn.plots import save_joints_figure
from handdyn.protocols import load_protocol
from handdyn.recordings import RECORDING_SUFFIXES, read_recording
from handdyn.report import image, link, paragraph, table, write_report
from handdyn.scaling import subject_urdf
from handdyn.signals import SmoothingSpline, normalise_to_range
from handdyn.timeseries import TimeSeries
from handdyn.viewer import animation_html

CONFIG_NAME = "validation.toml"
SUMMARY_COLUMNS = (
    "recording", "side", "joint", "r", "endpoint_difference_percent", "tmc_pinch_rad", "tmc_in_barroso_range",
    "tmc_in_leon_range", "limit_excess_rad", "status", "error",
)
MANIFEST = ".handdyn-done.json"  # written last into a recording's folder: its results are complete
#: The fingers the paper drives with the index finger's normalised kinematics.
FOLLOWING_FINGERS = ("middle", "ring", "small")


def load_config(path: str | Path | None = None) -> dict:
    return load_toml(CONFIG_NAME, path)


def model_segment_lengths() -> dict[str, float]:
    """Table 1's segment lengths [m], for the hand-size check."""
    from handdyn.parameters import load_parameters

    return {name: segment.length for name, segment in load_parameters().segments.items()}


def measurement_options(config: dict) -> dict:
    """measure()'s keyword arguments from a validation config."""
    processing = config["processing"]
    cutoff = float(processing["smoothing_hz"])
    if not (np.isfinite(cutoff) and cutoff >= 0):
        raise InputError(f"smoothing_hz {cutoff:g}: expected a cut-off frequency > 0 [Hz] (0: the paper's spline)",
                         field="processing.smoothing_hz")
    return {
        "side": processing["side"],
        "max_gap": int(processing["max_gap_frames"]),
        "smoothing": Smoothing(float(processing["smoothing_p"]), bool(processing["normalize_abscissa"]),
                               cutoff if cutoff > 0 else None),
        "limits": Limits.from_config(config["plausibility"], config["literature"]["leon_range"]),
        "model_lengths": model_segment_lengths(),
    }


def measure_file(path: str | Path, config: dict, mapping: dict[str, str] | None = None) -> Measurement:
    """Steps 1-5 for one recording: read -> markers by protocol -> gaps -> side -> raw angles ->
    plausibility -> smoothing (handdyn.measure). Times are the recording's own."""
    protocol = load_protocol(config["processing"]["protocol"])
    return measure(read_recording(path), protocol, mapping, **measurement_options(config))


def smoothed_angles(
    path: str | Path, mapping: dict[str, str] | None = None, max_gap: int = DEFAULT_MAX_GAP,
    smoothing_p: float = 0.998, normalize_abscissa: bool = True,
) -> TimeSeries:
    """The paper's smoothed joint angles of one recording (paper protocol, no plausibility
    checks), on the recording's own time. Angles in [rad]."""
    recording = read_recording(path)
    return measure(recording, load_protocol("paper"), mapping, max_gap=max_gap,
                   smoothing=Smoothing(smoothing_p, normalize_abscissa)).angles


def expected_from_angles(hand: Hand, angles: TimeSeries, from_posture: str, to_posture: str) -> TimeSeries:
    """The 15 expected joint angles: each measured angle normalised to the model's range, the
    middle, ring and small fingers following the index's normalised pattern."""
    start, end = hand.posture(from_posture), hand.posture(to_posture)
    q = np.tile(start, (len(angles), 1))  # a joint the protocol does not measure holds its start
    for joint in MEASURED_JOINTS:
        if joint in angles.names:
            k = hand.joint_index(joint)
            q[:, k] = normalise_to_range(angles.column(joint), start[k], end[k])
    for finger in FOLLOWING_FINGERS:
        for level in ("mcp", "pip", "dip"):
            if f"index_{level}" in angles.names:
                k = hand.joint_index(f"{finger}_{level}")
                q[:, k] = normalise_to_range(angles.column(f"index_{level}"), start[k], end[k])
    return TimeSeries(angles.time, q, hand.joint_names, "rad")


START_MODES = ("expected", "rest")
METHODS = ("plane", "ik")


def initial_velocity(expected: TimeSeries, dynamics: dict) -> np.ndarray | None:
    """The simulation's initial velocities: the expected motion's, or None (rest)."""
    mode = dynamics.get("start", "expected")
    if mode not in START_MODES:
        raise InputError(f"unknown start '{mode}': expected one of {', '.join(START_MODES)}", field="start")
    if mode == "rest":
        return None
    return joint_derivatives(expected.time, expected.values, dynamics["derivatives"])[0][0]


def raw_expected(hand: Hand, angles: TimeSeries) -> TimeSeries:
    """The 15 joint angles straight from the measured ones, without normalisation: the thumb and
    index as measured (the TMC angle from its value in the first frame, since Barroso's frame
    measures it from another zero), the middle, ring and small fingers as the index."""
    q = np.zeros((len(angles), hand.nq))
    for joint in MEASURED_JOINTS:
        if joint in angles.names:
            values = angles.column(joint)
            q[:, hand.joint_index(joint)] = values - values[0] if joint == "thumb_tmc" else values
    for finger in FOLLOWING_FINGERS:
        for level in ("mcp", "pip", "dip"):
            if f"index_{level}" in angles.names:
                q[:, hand.joint_index(f"{finger}_{level}")] = angles.column(f"index_{level}")
    return TimeSeries(angles.time, q, hand.joint_names, "rad")


def _hand_from_text(urdf: str) -> Hand:
    import tempfile

    from handdyn.hand import load_hand

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "subject.urdf"
        path.write_text(urdf)
        return load_hand(path)


@dataclass
class RecordingResult:
    name: str
    path: Path
    angles: TimeSeries | None = None
    run: DynamicsRun | None = None
    metrics: list = field(default_factory=list)
    plane_angles: TimeSeries | None = None  # with method "ik": the paper's angles, for comparison
    ik_rms_error_m: float = float("nan")
    method_difference_deg: dict = field(default_factory=dict)
    scaled_run: DynamicsRun | None = None  # with "scaled": the subject's own model, raw angles
    scaled_metrics: list = field(default_factory=list)
    scale_ratios: dict = field(default_factory=dict)
    subject_urdf: str | None = None
    seconds: float = 0.0
    error: str | None = None
    tmc_pinch_rad: float = float("nan")
    resumed: bool = False
    side: str = ""
    findings: list = field(default_factory=list)  # plausibility findings (handdyn.plausibility)
    accepted: bool = False                         # implausible, run anyway (--accept-implausible)
    measurement: Measurement | None = None

    @property
    def ok(self) -> bool:
        return self.error is None and (not self.findings or self.accepted)

    @property
    def status(self) -> str:
        if self.error is not None:
            return "failed"
        if self.findings:
            return "accepted-implausible" if self.accepted else "implausible"
        return "ok"

    @property
    def measured_joints(self) -> tuple[str, ...]:
        """The thumb and index joints the recording's protocol measured, in MEASURED_JOINTS order."""
        measured = self.angles.names if self.angles is not None else self.joints_measured
        return tuple(j for j in MEASURED_JOINTS if j in measured)

    joints_measured: tuple = ()  # kept for a resumed result, which has no angles
    smoothing: str = ""
    smoothing_rms_rad: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)  # what was not measured, the reader's repairs
    tmc_measured_rad: float = float("nan")      # the raw Barroso TMC angle at the end of the take

    @property
    def reason(self) -> str:
        return self.error if self.error is not None else "; ".join(self.findings)


def validate_recording(hand: Hand, path: Path, config: dict, mapping: dict | None) -> RecordingResult:
    """Run the whole validation of one recording in memory (nothing written)."""
    processing = config["processing"]
    result = RecordingResult(path.stem, path)
    start = clock.perf_counter()
    method = processing.get("method", "plane")
    if method not in METHODS:
        result.error = f"unknown method '{method}': expected one of {', '.join(METHODS)}"
        return result
    try:
        measurement = measure_file(path, config, mapping)
        result.measurement, result.side, result.findings = measurement, measurement.side, measurement.findings
        result.smoothing, result.smoothing_rms_rad = measurement.smoothing, measurement.smoothing_rms_rad
        result.notes = measurement.notes
        if "thumb_tmc" in measurement.raw.names:
            result.tmc_measured_rad = float(np.median(measurement.raw.column("thumb_tmc")[-10:]))
        result.angles = measurement.angles
        result.accepted = bool(processing["accept_implausible"])
        if result.findings and not result.accepted:
            result.seconds = clock.perf_counter() - start
            return result
        if method == "ik":
            # Raw markers -> IK angles -> the paper's smoothing spline, as the plane method does.
            ik = ik_from_recording(hand, path, mapping, None, smoothing_p=None)
            time = ik.angles.time
            smooth = SmoothingSpline(time, ik.angles.select(MEASURED_JOINTS), float(processing["smoothing_p"]),
                                     normalize=bool(processing["normalize_abscissa"]))(time)
            result.plane_angles = result.angles
            result.angles = TimeSeries(time, smooth, MEASURED_JOINTS, "rad")
            result.ik_rms_error_m = float(np.median(ik.rms_error))
            result.method_difference_deg = {
                joint: float(np.degrees(np.sqrt(np.mean((result.angles.column(joint) - result.plane_angles.column(joint)) ** 2))))
                for joint in MEASURED_JOINTS
            }
        expected = expected_from_angles(hand, result.angles, processing["from_posture"], processing["to_posture"])
        result.run = run_dynamics(hand, expected, config["dynamics"], v0=initial_velocity(expected, config["dynamics"]))
        result.metrics = result.run.metrics
        if processing.get("scaled", False):
            result.subject_urdf, result.scale_ratios = subject_urdf(path, mapping)
            subject = _hand_from_text(result.subject_urdf)
            raw = raw_expected(subject, result.angles)
            result.scaled_run = run_dynamics(subject, raw, config["dynamics"], v0=initial_velocity(raw, config["dynamics"]))
            result.scaled_metrics = result.scaled_run.metrics
        result.tmc_pinch_rad = float(result.run.simulation.q.column("thumb_tmc")[-1])
    except HanddynError as error:
        result.error = str(error)
    result.seconds = clock.perf_counter() - start
    return result


def literature_ranges(config: dict) -> tuple[tuple[float, float], tuple[float, float]]:
    mean, sd = config["literature"]["barroso_mean_sd"]
    return (mean - sd, mean + sd), tuple(config["literature"]["leon_range"])


def _within(value: float, bounds) -> bool:
    return bool(bounds[0] <= value <= bounds[1])


def write_recording_outputs(hand: Hand, result: RecordingResult, out: Path, export: str = "none") -> None:
    folder = out / result.name
    run, angles = result.run, result.angles
    if run is None or angles is None or result.measurement is None:
        raise ValueError(f"{result.name}: only a finished recording has outputs to write")
    angles.write_csv(folder / "angles.csv")
    write_measurement_files(result.measurement, folder)
    write_dynamics_files(run, folder)
    for digit in ("index", "thumb"):
        save_joints_figure(
            folder / f"{digit}.png", run.expected, run.simulation.q, hand.digits[digit],
            f"{result.name}, {digit}: expected vs obtained (cf. the paper's Fig. {13 if digit == 'index' else 14})",
        )
    animation_html(hand, run.expected.time, run.expected, folder / "animation.html", overlay=run.simulation.q,
                   title=f"handdyn validation, {result.name}: expected (opaque) vs simulated (translucent)")
    if result.plane_angles is not None:
        result.plane_angles.write_csv(folder / "plane_angles.csv")
        save_joints_figure(folder / "methods.png", result.plane_angles, angles, MEASURED_JOINTS,
                           f"{result.name}: plane projection (blue) vs inverse kinematics (red)")
    if result.scaled_run is not None and result.subject_urdf is not None:
        atomic_write_text(folder / "scaled" / "subject.urdf", result.subject_urdf)
        write_dynamics_files(result.scaled_run, folder / "scaled")
    if export == "opensim":
        from handdyn.opensim import write_storage, write_trc
        from handdyn.recordings import read_recording

        target = folder / "opensim"
        target.mkdir(exist_ok=True)
        write_storage(target / "expected.mot", run.expected)
        write_storage(target / "simulated.mot", run.simulation.q)
        write_storage(target / "torques.sto", run.torques)
        recording = read_recording(result.path)
        write_trc(target / "markers.trc", recording.time - recording.time[0], recording.markers, recording.frame_rate)


def write_measurement_files(measurement: Measurement, folder: Path) -> None:
    """raw_angles.csv, fills.csv (every gap filled) and checks.csv (per joint: raw range, sign
    conditioning, what the smoothing removed)."""
    measurement.raw.write_csv(folder / "raw_angles.csv")
    with atomic_output(folder / "fills.csv") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(("marker", "start_frame", "frames", "method"))
        for fill in measurement.fills:
            writer.writerow([spreadsheet_safe(fill.marker), f"{fill.start_frame:g}", fill.frames, fill.method])
    with atomic_output(folder / "checks.csv") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(("joint", "raw_min_rad", "raw_max_rad", "sign_ill_conditioned_fraction", "smoothing_rms_rad"))
        for k, joint in enumerate(measurement.raw.names):
            values = measurement.raw.values[:, k]
            writer.writerow([joint, f"{values.min():.6g}", f"{values.max():.6g}",
                             f"{measurement.sign_conditioning.get(joint, 0.0):.4f}",
                             f"{measurement.smoothing_rms_rad[joint]:.6g}"])


def write_summary(results: list[RecordingResult], config: dict, path: Path) -> None:
    barroso, leon = literature_ranges(config)
    with atomic_output(path) as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(SUMMARY_COLUMNS)
        for r in results:
            if not r.ok:
                writer.writerow([spreadsheet_safe(r.name), r.side, "", "", "", "", "", "", "", r.status,
                                 spreadsheet_safe(r.reason)])
                continue
            tmc = r.tmc_pinch_rad
            # Without a measured TMC angle the model's thumb_tmc holds still: no Q1 to compare.
            tmc_cells = ([f"{tmc:.4f}", _within(tmc, barroso), _within(tmc, leon)]
                         if "thumb_tmc" in r.measured_joints else ["", "", ""])
            by_joint = {m.joint: m for m in r.metrics}
            for joint in r.measured_joints:
                m = by_joint[joint]
                writer.writerow([
                    spreadsheet_safe(r.name), r.side, joint, f"{m.r:.6f}", f"{m.endpoint_difference_percent:.4f}",
                    *tmc_cells, f"{m.limit_excess_rad:.6g}", r.status, spreadsheet_safe(r.reason) if r.accepted else "",
                ])


def write_timings(results: list[RecordingResult], path: Path) -> None:
    """Computation time per recording (Table 4). Kept out of summary.csv, whose content depends
    on the input alone and is byte-identical from run to run."""
    with atomic_output(path) as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(("recording", "seconds", "status"))
        for r in results:
            writer.writerow([r.name, f"{r.seconds:.4f}", "resumed" if r.resumed else ("ok" if r.ok else "failed")])


def _described_as_synthetic(data_dir: Path) -> bool:
    """Whether the recordings' folder says they are synthetic (the shipped sample data does)."""
    readme = data_dir / "README.md"
    try:
        return readme.is_file() and "synthetic" in readme.read_text(errors="replace")[:4000].lower()
    except OSError:
        return False


def write_folder_report(results: list[RecordingResult], config: dict, path: Path,
                        data_dir: Path | None = None) -> None:
    ok = [r for r in results if r.ok]
    barroso, leon = literature_ranges(config)
    paper3, paper4 = config["paper"]["table3"], config["paper"]["table4"]
    measured = [m for r in ok for m in r.metrics if m.joint in r.measured_joints]

    def per_joint(r, cell):
        by_joint = {m.joint: m for m in r.metrics}
        return [cell(by_joint[j]) if j in r.measured_joints else "-" for j in MEASURED_JOINTS]

    rs = [m.r for m in measured]
    diffs = [m.endpoint_difference_percent for m in measured]
    sections = []
    if measured:
        sections.append(("Table 3: expected vs obtained (thumb and index joints)", [
            table(
                ["", "paper", "handdyn"],
                [
                    ["r, lowest", f"{paper3['r_min']:.4f}", f"{min(rs):.4f}"],
                    ["r, highest", f"{paper3['r_max']:.4f}", f"{max(rs):.4f}"],
                    ["end-point difference, lowest [%]", f"{paper3['difference_min_percent']:.2f}", f"{min(diffs):.3g}"],
                    ["end-point difference, highest [%]", f"{paper3['difference_max_percent']:.2f}", f"{max(diffs):.3g}"],
                    ["end-point difference, mean [%]", f"{paper3['difference_mean_percent']:.2f}", f"{np.mean(diffs):.3g}"],
                ],
            ),
            paragraph("Correlation coefficient r per recording and joint:"),
            table(
                ["recording"] + list(MEASURED_JOINTS),
                [[r.name] + per_joint(r, lambda m: f"{m.r:.4f}") for r in ok],
            ),
            paragraph("End-point difference [%] per recording and joint:"),
            table(
                ["recording"] + list(MEASURED_JOINTS),
                [[r.name] + per_joint(r, lambda m: f"{m.endpoint_difference_percent:.3g}") for r in ok],
            ),
        ]))
    rows = []
    for k, r in enumerate(results):
        paper_s = paper4["seconds"][k] if k < len(paper4["seconds"]) else float("nan")
        paper_q = paper4["tmc_pinch_rad"][k] if k < len(paper4["tmc_pinch_rad"]) else float("nan")
        if r.ok and "thumb_tmc" not in r.measured_joints:
            rows.append([r.name, f"{paper_s:.3f}", f"{r.seconds:.3f}", f"{paper_q:.4f}", "not measured", "", ""])
        elif r.ok:
            rows.append([r.name, f"{paper_s:.3f}", f"{r.seconds:.3f}", f"{paper_q:.4f}", f"{r.tmc_pinch_rad:.4f}",
                         "yes" if _within(r.tmc_pinch_rad, barroso) else "no",
                         "yes" if _within(r.tmc_pinch_rad, leon) else "no"])
        else:
            rows.append([r.name, f"{paper_s:.3f}", r.status, f"{paper_q:.4f}", "", "", ""])
    sections.append(("Table 4: TMC angle in the pinch posture and computation time", [
        paragraph(f"Barroso: {config['literature']['barroso_mean_sd'][0]} ± {config['literature']['barroso_mean_sd'][1]} rad "
                  f"({barroso[0]:.4f} to {barroso[1]:.4f}); Leon: {leon[0]} to {leon[1]} rad. The paper's k-th "
                  "subject is set beside our k-th recording. handdyn's time covers the whole processing of the "
                  "recording (reading, angles, smoothing, RNEA, ABA, metrics); the paper's is MotionSolve's."),
        table(["recording", "paper time [s]", "handdyn time [s]", "paper Q1 [rad]", "handdyn Q1 [rad]",
               "within Barroso", "within Leon"], rows),
    ]))
    scaled = [r for r in ok if r.scaled_metrics]
    if scaled:
        rows = []
        for r in scaled:
            plain = {m.joint: m for m in r.metrics}
            for m in r.scaled_metrics:
                if m.joint in MEASURED_JOINTS:
                    p = plain[m.joint]
                    rows.append([r.name, m.joint, f"{p.r:.4f}", f"{m.r:.4f}", f"{p.endpoint_difference_percent:.3g}",
                                 f"{m.endpoint_difference_percent:.3g}", f"{np.degrees(p.obtained_final_rad):.1f}",
                                 f"{np.degrees(m.obtained_final_rad):.1f}"])
        sections.append(("Normalised to the generic model (the paper) vs the subject's own scaled model", [
            paragraph("Scaled: each subject's model scaled from the markers (handdyn.scaling; "
                      "NAME/scaled/subject.urdf), driven by the raw measured angles, no normalisation."),
            table(["recording", "scale: index proximal", "thumb metacarpal", "palm"], [
                [r.name] + [f"{r.scale_ratios[k]:.3f}" for k in ("index_proximal", "thumb_metacarpal", "palm")]
                for r in scaled]),
            table(["recording", "joint", "r normalised", "r scaled", "end-point diff. normalised [%]",
                   "end-point diff. scaled [%]", "final angle normalised [deg]", "final angle scaled [deg]"], rows),
        ]))
    compared = [r for r in ok if r.method_difference_deg]
    if compared:
        sections.append(("Inverse kinematics vs the paper's plane projection", [
            paragraph("RMS difference between the two methods' smoothed joint angles [deg], and the median RMS "
                      "distance between model and measured markers after inverse kinematics. The plane "
                      "projection's TMC angle is measured from a different zero (Barroso's frame), so its "
                      "difference is mostly an offset; the simulation uses the inverse-kinematics angles."),
            table(["recording"] + list(MEASURED_JOINTS) + ["IK marker error [mm]"],
                  [[r.name] + [f"{r.method_difference_deg[j]:.2f}" for j in MEASURED_JOINTS]
                   + [f"{1e3 * r.ik_rms_error_m:.2f}"] for r in compared]),
        ]))
    sections.append(("Side, plausibility and smoothing", [
        paragraph("Each recording's hand (a left hand is mirrored onto the right-hand model), the plausibility "
                  "checks on its raw angles and markers (handdyn.plausibility), and what the smoothing removed: "
                  "the RMS of raw minus smoothed angle per joint [deg]."),
        table(["recording", "side", "status", "findings", "smoothing"] + list(MEASURED_JOINTS), [
            [r.name, r.side or "-", r.status, r.reason if r.findings else "-", r.smoothing or "-"]
            + [f"{np.degrees(r.smoothing_rms_rad[j]):.2f}" if j in r.smoothing_rms_rad else "-" for j in MEASURED_JOINTS]
            for r in results]),
        paragraph("The measured (raw) TMC angle at the end of the take beside Barroso's and Leon's ranges. Barroso's "
                  "frame measures from its z axis (TMCD to TMCV), so this value depends on where those markers sit; "
                  "the table above (Q1 in the pinch) compares the model's simulated TMC angle, as the paper does."),
        table(["recording", "measured TMC at the end [rad]", "within Barroso", "within Leon"], [
            [r.name, f"{r.tmc_measured_rad:.4f}", "yes" if _within(r.tmc_measured_rad, barroso) else "no",
             "yes" if _within(r.tmc_measured_rad, leon) else "no"] for r in results if np.isfinite(r.tmc_measured_rad)]),
    ]))
    failed = [r for r in results if not r.ok]
    if failed:
        sections.append(("Recordings that failed or are implausible", [
            table(["recording", "status", "reason"], [[r.name, r.status, r.reason] for r in failed])]))
    for r in ok:
        sections.append((f"{r.name}", [
            image(f"{r.name}/index.png", f"{r.name} index"), image(f"{r.name}/thumb.png", f"{r.name} thumb"),
            link(f"{r.name}/animation.html", "3D animation: expected (opaque) and simulated (translucent) hands"),
        ] + ([image(f"{r.name}/methods.png", f"{r.name} methods")] if r.method_difference_deg else [])))
    sections.append(("About these results", [paragraph(
        "Angles follow the paper's marker method; each is smoothed (spline p = 0.998, normalised "
        "abscissa) and normalised to the model's range from the initial pose to the lateral pinch "
        "posture; middle, ring and small fingers follow the index. Torques by RNEA, simulation by ABA "
        f"starting {'at rest' if config['dynamics'].get('start') == 'rest' else 'in the expected initial state'}."
        + (" These recordings are synthetic, as their folder's README.md says (handdyn's sample data)."
           if data_dir is not None and _described_as_synthetic(data_dir) else ""), "note")]))
    processing, dynamics = config["processing"], config["dynamics"]
    inputs = [("recordings", str(data_dir.resolve()) if data_dir is not None else ""),
              ("protocol", str(processing.get("protocol", "paper"))), ("side", str(processing.get("side", "auto"))),
              ("angles", str(processing.get("method", "plane"))),
              ("smoothing", f"Butterworth {processing['smoothing_hz']:g} Hz" if processing.get("smoothing_hz")
               else f"spline p = {processing.get('smoothing_p', 0.998):g}"),
              ("gaps filled up to", f"{processing.get('max_gap_frames')} frames"),
              ("simulation", f"{dynamics.get('integrator')} integrator, {dynamics.get('interpolation')} torque, "
                             f"start {dynamics.get('start')}")]
    write_report(path, "handdyn validation of the lateral pinch model", sections, inputs)


def find_recordings(data_dir: Path) -> list[Path]:
    if not data_dir.is_dir():
        raise InputError("no such folder", path=str(data_dir))
    files = sorted(p for p in data_dir.iterdir() if p.is_file() and p.suffix.lower() in RECORDING_SUFFIXES)
    if not files:
        raise InputError(f"no recordings ({', '.join(RECORDING_SUFFIXES)} files) in this folder", path=str(data_dir))
    return files


def folder_names(recordings: list[Path]) -> dict[Path, str]:
    """A safe, distinct output folder name per recording: its stem, unless that is empty, starts
    with a dot (``..``, ``.hidden``) or collides with another's ignoring case (``s.csv``, ``S.CSV``)."""
    names, taken = {}, set()
    for path in recordings:
        stem = path.stem
        base = stem.lstrip(".") or "recording"
        base = base if base == stem else f"_{base}"
        name, k = base, 2
        while name.casefold() in taken:
            name, k = f"{base}-{k}", k + 1
        taken.add(name.casefold())
        names[path] = name
    return names


def default_output(data_dir: Path) -> Path:
    """A new folder beside the data: DATA_DIR-validation."""
    data_dir = data_dir.resolve()
    return data_dir.parent / f"{data_dir.name}-validation"


@dataclass
class ValidationRun:
    results: list[RecordingResult] = field(default_factory=list)
    out: Path = Path(".")

    @property
    def failed(self) -> list[RecordingResult]:
        return [r for r in self.results if not r.ok]


_WORKER_HAND: dict = {}


def _worker_hand(urdf: str | None) -> Hand:
    """The hand of this process (loaded once per worker process)."""
    if urdf not in _WORKER_HAND:
        from handdyn.hand import load_hand

        _WORKER_HAND[urdf] = load_hand(urdf)
    return _WORKER_HAND[urdf]


OUTPUT_FILES = ("angles.csv", "raw_angles.csv", "fills.csv", "checks.csv", "expected.csv", "torques.csv",
                "simulated.csv", "metrics.csv", "index.png", "thumb.png", "animation.html")


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _seal(record: dict) -> str:
    return hashlib.sha256(json.dumps(record, sort_keys=True).encode()).hexdigest()


def _sealed(record: dict) -> str:
    """The manifest's JSON with a hash of its own content: an edited manifest is not trusted."""
    return json.dumps(dict(record, seal=_seal(record)), indent=1, sort_keys=True)


def _fingerprint(path: Path, config: dict, mapping: dict | None, urdf: str | None = None) -> dict:
    """What a recording's results depend on: the input's bytes, the parameters, the model's URDF,
    the version."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        handdyn_version = version("handdyn")
    except PackageNotFoundError:
        handdyn_version = "unknown"
    return {
        "input_sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
        "config_sha256": hashlib.sha256(json.dumps([config, mapping], sort_keys=True).encode()).hexdigest(),
        "model_sha256": _sha256(Path(urdf)) if urdf else "",
        "handdyn": handdyn_version,
    }


def _resumed(path: Path, folder: Path, fingerprint: dict, name: str) -> RecordingResult | None:
    """The finished result of an earlier run, if it is provably complete and up to date: the same
    fingerprint, and every result file with the bytes the manifest recorded. Anything else (a
    missing or edited file, a malformed manifest) means: compute again."""
    manifest = folder / MANIFEST
    if not manifest.is_file() or not all((folder / n).is_file() for n in OUTPUT_FILES):
        return None
    try:
        saved = json.loads(manifest.read_text())
        seal = saved.pop("seal")
        if seal != _seal(saved) or saved.get("fingerprint") != fingerprint or any(
                saved["files"][n] != _sha256(folder / n) for n in OUTPUT_FILES):
            return None
        return _result_from_manifest(path, name, saved)
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError, ValueError, AttributeError):
        return None


def _result_from_manifest(path: Path, name: str, saved: dict) -> RecordingResult:
    metrics = [JointMetrics(**m) for m in saved["metrics"]]
    return RecordingResult(name, path, metrics=metrics, seconds=saved["seconds"],
                           tmc_pinch_rad=saved["tmc_pinch_rad"], resumed=True,
                           ik_rms_error_m=saved.get("ik_rms_error_m", float("nan")),
                           method_difference_deg=saved.get("method_difference_deg", {}),
                           scaled_metrics=[JointMetrics(**m) for m in saved.get("scaled_metrics", [])],
                           scale_ratios=saved.get("scale_ratios", {}), side=saved.get("side", ""),
                           findings=saved.get("findings", []), accepted=saved.get("accepted", False),
                           joints_measured=tuple(saved.get("joints_measured", MEASURED_JOINTS)),
                           smoothing=saved.get("smoothing", ""), smoothing_rms_rad=saved.get("smoothing_rms_rad", {}),
                           notes=saved.get("notes", []), tmc_measured_rad=saved.get("tmc_measured_rad", float("nan")))


def process_recording(task: tuple) -> RecordingResult:
    """One recording, computed and its files written (the manifest last): the unit of work of
    every scheduler. Returns the result without its time series, so a long batch stays small."""
    urdf, path, config, mapping, out, resume, name = task
    path, folder = Path(path), Path(out) / name
    if not inside(folder, out) or folder.resolve() == Path(out).resolve():
        raise InputError(f"recording folder '{name}' would lie outside the output folder", path=str(out))
    fingerprint = _fingerprint(path, config, mapping, urdf)
    if resume and (done := _resumed(path, folder, fingerprint, name)) is not None:
        return done
    hand = _worker_hand(urdf)
    result = validate_recording(hand, path, config, mapping)
    result.name = name
    (folder / MANIFEST).unlink(missing_ok=True)  # from here on the folder is not a finished result
    if result.ok:
        write_recording_outputs(hand, result, Path(out), config.get("output", {}).get("export", "none"))
        atomic_write_text(folder / MANIFEST, _sealed({
            "fingerprint": fingerprint, "files": {n: _sha256(folder / n) for n in OUTPUT_FILES},
            "seconds": result.seconds, "tmc_pinch_rad": result.tmc_pinch_rad,
            "metrics": [asdict(m) for m in result.metrics], "ik_rms_error_m": result.ik_rms_error_m,
            "method_difference_deg": result.method_difference_deg,
            "scaled_metrics": [asdict(m) for m in result.scaled_metrics], "scale_ratios": result.scale_ratios,
            "side": result.side, "findings": result.findings, "accepted": result.accepted,
            "joints_measured": list(result.measured_joints),
            "smoothing": result.smoothing, "smoothing_rms_rad": result.smoothing_rms_rad, "notes": result.notes,
            "tmc_measured_rad": result.tmc_measured_rad,
        }))
    return replace(result, angles=None, run=None, plane_angles=None, scaled_run=None, subject_urdf=None,
                   measurement=None, joints_measured=result.measured_joints)


def remove_partial_files(out: Path, folders) -> int:
    """Delete handdyn's own temporary files an interrupted run left in ``out`` and its recording
    ``folders`` (complete files are renamed; nothing else, and nowhere else, is touched)."""
    leftovers = []
    for folder in [out, *(out / name for name in folders)]:
        if folder.is_dir():
            leftovers += [p for p in folder.glob(f"{TEMP_PREFIX}*.part") if p.is_file()]
    for path in leftovers:
        path.unlink(missing_ok=True)
    return len(leftovers)


def remove_stale_folders(out: Path, current) -> list[str]:
    """Recording folders of an earlier run whose recording is gone: handdyn's files removed (and
    the folder, if that empties it). Returns their names."""
    stale = []
    for folder in sorted(p for p in out.iterdir() if p.is_dir() and (p / MANIFEST).is_file() and p.name not in current):
        for name in (*OUTPUT_FILES, "plane_angles.csv", "methods.png", MANIFEST):
            (folder / name).unlink(missing_ok=True)
        with contextlib.suppress(OSError):
            folder.rmdir()
        stale.append(folder.name)
    return stale


def _run_tasks(tasks: list[tuple], jobs: int, scheduler: str | None):
    """Yield results as they complete: in this process, in local processes, or on a Dask cluster."""
    if scheduler:
        try:
            from dask.distributed import Client, as_completed
        except ImportError:
            raise InputError("--scheduler needs dask.distributed: pip install 'handdyn[cluster]'") from None
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as error:
            raise InputError(f"cannot reach the Dask scheduler at {scheduler} ({error})") from None
        with client:
            _check_cluster_sees(client, tasks)
            futures = client.map(process_recording, tasks, pure=False)
            for future in as_completed(futures):
                yield future.result()
        return
    if jobs <= 1 or len(tasks) <= 1:
        for task in tasks:
            yield process_recording(task)
        return
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures import as_completed as completed

    _before_fork()
    pool = ProcessPoolExecutor(max_workers=min(jobs, len(tasks)), initializer=_worker_init)
    try:
        for future in completed([pool.submit(process_recording, task) for task in tasks]):
            yield future.result()
    except BaseException:  # Ctrl-C, or the caller stopped: queued work is cancelled, workers stop now
        processes = list((pool._processes or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.terminate()
        raise
    pool.shutdown()


def unseen_paths(expected: dict[str, int]) -> list[str]:
    """The paths (file -> size in bytes, folder -> -1) that this machine does not see as given."""
    unseen = []
    for path, size in expected.items():
        where = Path(path)
        if not (where.is_dir() if size < 0 else where.is_file() and where.stat().st_size == size):
            unseen.append(path)
    return unseen


def _check_cluster_sees(client, tasks: list[tuple]) -> None:
    """Every Dask worker reads the recordings and writes the output folder at the paths the
    client gives: the workers need the client's filesystem (shared, at the same paths)."""
    expected = {task[1]: Path(task[1]).stat().st_size for task in tasks}
    expected[tasks[0][4]] = -1
    expected[tasks[0][0]] = Path(tasks[0][0]).stat().st_size
    for worker, unseen in client.run(unseen_paths, expected).items():
        if unseen:
            raise InputError(
                f"the Dask worker {worker} does not see {unseen[0]}"
                + (f" (and {len(unseen) - 1} more)" if len(unseen) > 1 else "")
                + ": the workers read the recordings and write the results at the client's paths, so they need "
                "the same filesystem (a shared one, mounted at the same place)")


def _before_fork() -> None:
    """What every worker would do first, done once here so that the forked workers share it: the
    fonts of the figures loaded, and the objects made so far frozen out of the garbage
    collector's passes (which would also copy the shared memory into each worker)."""
    import gc

    from handdyn.plots import prepare_joints_figure

    prepare_joints_figure(3)
    gc.freeze()


def _worker_init() -> None:
    """A worker ignores Ctrl-C (its parent decides) and dies with its parent (Linux)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from handdyn.meshcat_server import _die_with_parent

    _die_with_parent()


def validate(
    hand: Hand, data_dir: str | Path, out: str | Path | None = None, *, overwrite: bool = False,
    markers: str | Path | None = None, config_path: str | Path | None = None, max_gap: int | None = None,
    start: str | None = None, jobs: int | None = None, scheduler: str | None = None,
    resume: bool = False, method: str | None = None, export: str | None = None, scaled: bool | None = None,
    protocol: str | None = None, side: str | None = None, smoothing_hz: float | None = None,
    accept_implausible: bool | None = None, progress=print,
) -> ValidationRun:
    """``handdyn validate``: every recording of ``data_dir`` -> ``out`` (see the module docstring).

    ``jobs``: local worker processes (default: all cores); ``scheduler``: the address of a Dask
    scheduler to run the recordings on instead. Every way gives the same files. ``resume``: keep
    the results of recordings already complete and up to date in ``out`` (same input bytes, same
    parameters, same handdyn) and compute the others; ``overwrite`` redoes everything.
    """
    data_dir = Path(data_dir)
    recordings = find_recordings(data_dir)
    out = Path(out) if out else default_output(data_dir)
    if inside(out, data_dir) or inside(data_dir, out):
        raise InputError(f"the output folder is, contains or lies inside the input folder {data_dir}: choose "
                         "another --out", path=str(out))
    if out.exists() and not out.is_dir():
        raise InputError("exists and is not a directory", path=str(out))
    if resume and overwrite:
        raise InputError("--resume keeps finished results and --force redoes them: choose one")
    with output_lock(out):
        return _validate_locked(hand, data_dir, recordings, out, overwrite=overwrite, markers=markers,
                                config_path=config_path, max_gap=max_gap, start=start, jobs=jobs, scheduler=scheduler,
                                resume=resume, method=method, export=export, scaled=scaled, protocol=protocol,
                                side=side, smoothing_hz=smoothing_hz, accept_implausible=accept_implausible,
                                progress=progress)


def _validate_locked(hand, data_dir, recordings, out, *, overwrite, markers, config_path, max_gap, start, jobs,
                     scheduler, resume, method, export, scaled, protocol, side, smoothing_hz, accept_implausible,
                     progress) -> ValidationRun:
    from tqdm import tqdm

    claim_output_dir(out, overwrite or resume, "validate")
    names = folder_names(recordings)
    remove_partial_files(out, names.values())
    stale = remove_stale_folders(out, set(names.values()))
    if stale:
        progress(f"removed the results of recordings no longer in {data_dir}: {', '.join(stale)}")
    config = load_config(config_path)
    if max_gap is not None:
        config["processing"]["max_gap_frames"] = max_gap
    if start is not None:
        config["dynamics"]["start"] = start
    if method is not None:
        config["processing"]["method"] = method
    if scaled is not None:
        config["processing"]["scaled"] = scaled
    if export is not None:
        config.setdefault("output", {})["export"] = export
    for key, value in (("protocol", protocol), ("side", side), ("smoothing_hz", smoothing_hz),
                       ("accept_implausible", accept_implausible)):
        if value is not None:
            config["processing"][key] = value
    mapping = resolve_mapping(markers, data_dir, tuple(load_protocol(config["processing"]["protocol"]).markers))
    # Absolute paths: a worker of a cluster runs in a directory of its own.
    urdf, target = str(Path(hand.urdf_path).resolve()), str(out.resolve())
    tasks = [(urdf, str(path.resolve()), config, mapping, target, resume, names[path]) for path in recordings]
    jobs = jobs or os.cpu_count() or 1
    by_name = {}
    bar = tqdm(total=len(tasks), unit="recording", disable=None, file=sys.stderr, leave=False)
    finished = 0
    try:
        for result in _run_tasks(tasks, jobs, scheduler):
            finished += 1
            by_name[result.name] = result
            bar.update()
            bar.clear()
            progress(printable(_progress_line(result, finished, len(tasks))))
    except KeyboardInterrupt:
        bar.close()
        progress(f"interrupted: {finished} of {len(tasks)} recordings finished (their results are complete); "
                 "--resume goes on from there")
        raise
    bar.close()
    run = ValidationRun(results=[replace(by_name[names[path]], path=path) for path in recordings], out=out)
    write_summary(run.results, config, out / "summary.csv")
    write_timings(run.results, out / "timings.csv")
    write_folder_report(run.results, config, out / "report.html", data_dir)
    return run


def _progress_line(result: RecordingResult, k: int, total: int) -> str:
    """The one line a finished recording prints."""
    if result.status == "implausible":
        return f"[{k}/{total}] {result.path.name}: IMPLAUSIBLE ({result.side} hand): {result.reason}"
    if not result.ok:
        return f"[{k}/{total}] {result.path.name}: FAILED: {result.error}"
    measured = [m for m in result.metrics if m.joint in result.measured_joints]
    worst = max(measured, key=lambda m: m.endpoint_difference_percent)
    how = "resumed (up to date)" if result.resumed else f"ok in {result.seconds:.2f} s, {result.side} hand"
    tmc = (f"TMC in pinch {result.tmc_pinch_rad:.4f} rad" if "thumb_tmc" in result.measured_joints
           else "TMC not measured")
    line = (f"[{k}/{total}] {result.path.name}: {how}; r min {min(m.r for m in measured):.4f}, end-point max "
            f"{worst.endpoint_difference_percent:.3g} % ({worst.joint}); {tmc}")
    beyond = [m for m in result.metrics if m.limit_excess_rad > 0]
    if beyond:
        line += "; warning: beyond the joint limits: " + ", ".join(f"{m.joint} by {m.limit_excess_rad:.3f} rad" for m in beyond)
    if result.accepted:
        line += f"; IMPLAUSIBLE, accepted: {result.reason}"
    if result.notes:
        line += "; note: " + "; ".join(result.notes)
    return line


if __name__ == "__main__":  # pragma: no cover - use `handdyn validate`
    sys.exit("use: handdyn validate DATA_DIR")
