"""handdyn against MuJoCo and a plain RK4 loop, on the paper's verification case and cohorts.

Run on demand (not in CI): ``make bench`` or ``python benchmarks/bench_dynamics.py``. Prints
tables and writes ``benchmarks/results/dynamics.json``. Every figure is the median of repeated
runs in this one process (cohorts: one run each), on this machine, in the same run.

1. Forward simulation of the verification torques (15 DOF, 10.37 s, 4300 samples), each engine
   at its coarsest setting whose end point is within 1e-4 rad of a reference solution (SciPy
   DOP853 at rtol 1e-10): handdyn RK4 (step = ``stride`` sample intervals), handdyn adaptive
   (DOP853, the loosest rtol), a plain Python RK4 loop over ``pinocchio.aba`` with the torque
   interpolant called at every stage, and MuJoCo (the same URDF through ``MjSpec``: same masses
   and inertias, a motor per joint, gravity and joint limits off; RK4 integrator; the torque
   held at its step-midpoint value during each step, which favours MuJoCo).
2. Inverse dynamics of the same 4300 samples: a Python loop over ``pinocchio.rnea``,
   ``rneaInParallel``, the whole ``handdyn.inverse_dynamics`` (spline derivatives + RNEA), and
   MuJoCo's ``mj_inverse`` in a loop.
3. ``handdyn validate`` of one sample recording, by stage.
5. The same forward simulation with passive joint elements, and inverse dynamics with a 10 N
   pinch force and with passive elements (issue: what the extensions cost).
4. A cohort of ``--trials`` recordings (the six sample recordings, cycled), computed without
   writing files, on 1 and 2 worker processes: trials per second.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pinocchio as pin

import handdyn
from handdyn.dynamics import joint_derivatives, rnea_batch, torque_interpolant
from pipelines.verification import expected_kinematics, load_config

ROOT = Path(__file__).resolve().parent.parent
TOLERANCE = 1e-4  # [rad], end-point error against the reference
STRIDES = (32, 24, 16, 12, 10, 8, 6, 4, 2, 1)
RTOLS = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)


def median_seconds(fn, repeats: int) -> float:
    fn()
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - start)
    return statistics.median(samples)


def mujoco_model(hand):
    import mujoco

    spec = mujoco.MjSpec.from_file(str(hand.urdf_path))
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    for joint in spec.joints:
        joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE  # limits would add constraint forces
    for name in hand.joint_names:
        actuator = spec.add_actuator()
        actuator.name, actuator.target, actuator.trntype = name, name, mujoco.mjtTrn.mjTRN_JOINT
        actuator.gainprm[0] = 1.0
        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    model = spec.compile()
    order = np.array([model.joint(n).qposadr[0] for n in hand.joint_names])
    actuators = np.array([model.actuator(n).id for n in hand.joint_names])
    return model, order, actuators


def plain_rk4(model, time_, tau_samples, q0, v0, stride):
    """What a user would write: RK4 over pinocchio.aba, the interpolant called at every stage."""
    data = model.createData()
    torque = torque_interpolant(time_, tau_samples)
    edges = time_[::stride] if (time_.size - 1) % stride == 0 else np.append(time_[::stride], time_[-1])
    q, v = q0.copy(), v0.copy()
    for t0, t1 in zip(edges[:-1], edges[1:]):
        h = t1 - t0
        k1v = pin.aba(model, data, q, v, torque(t0))
        k2v = pin.aba(model, data, q + h / 2 * v, v + h / 2 * k1v, torque(t0 + h / 2))
        k3v = pin.aba(model, data, q + h / 2 * (v + h / 2 * k1v), v + h / 2 * k2v, torque(t0 + h / 2))
        k4v = pin.aba(model, data, q + h * (v + h / 2 * k2v), v + h * k3v, torque(t1))
        q, v = (q + h / 6 * (v + 2 * (v + h / 2 * k1v) + 2 * (v + h / 2 * k2v) + (v + h * k3v)),
                v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v))
    return q, 4 * (edges.size - 1)


def mujoco_simulate(mj, time_, tau_samples, q0, v0, stride):
    import mujoco

    model, order, actuators = mj
    data = mujoco.MjData(model)
    torque = torque_interpolant(time_, tau_samples)
    dt = (time_[-1] - time_[0]) / (time_.size - 1) * stride
    steps = int(round((time_[-1] - time_[0]) / dt))
    model.opt.timestep = dt
    mids = torque(time_[0] + (np.arange(steps) + 0.5) * dt)
    data.qpos[order], data.qvel[order] = q0, v0
    ctrl = np.zeros(model.nu)
    for k in range(steps):
        ctrl[actuators] = mids[k]
        data.ctrl[:] = ctrl
        mujoco.mj_step(model, data)
    return data.qpos[order].copy(), 4 * steps


def forward_table(hand, t, q, tau, repeats, mj):
    v0 = joint_derivatives(t, q)[0][0]
    reference = handdyn.simulate(hand, t, tau, q[0], v0, integrator="adaptive", rtol=1e-10, atol=1e-12).q.values[-1]
    model = hand.model_with_gravity(False)
    rows = []

    def coarsest(name, settings, run, setting_name):
        for setting in settings:
            end, evaluations = run(setting)
            error = float(np.abs(end - reference).max())
            if error <= TOLERANCE:
                seconds = median_seconds(lambda: run(setting), repeats)
                rows.append({"engine": name, "setting": f"{setting_name} {setting:g}", "seconds": seconds,
                             "evaluations": evaluations, "endpoint_error_rad": error})
                return
        rows.append({"engine": name, "setting": "none within tolerance", "seconds": None, "evaluations": None,
                     "endpoint_error_rad": None})

    def handdyn_rk4(stride):
        r = handdyn.simulate(hand, t, tau, q[0], v0, stride=stride)
        return r.q.values[-1], r.evaluations

    def handdyn_adaptive(rtol):
        r = handdyn.simulate(hand, t, tau, q[0], v0, integrator="adaptive", rtol=rtol, atol=rtol * 1e-2)
        return r.q.values[-1], r.evaluations

    coarsest("handdyn rk4", STRIDES, handdyn_rk4, "stride")
    coarsest("handdyn adaptive (DOP853)", RTOLS, handdyn_adaptive, "rtol")
    coarsest("plain Python RK4 over pinocchio.aba", STRIDES, lambda s: plain_rk4(model, t, tau.values, q[0], v0, s), "stride")
    if mj is not None:
        coarsest("MuJoCo RK4 (mj_step loop)", STRIDES, lambda s: mujoco_simulate(mj, t, tau.values, q[0], v0, s), "stride")
    mujoco_seconds = next((r["seconds"] for r in rows if r["engine"].startswith("MuJoCo") and r["seconds"]), None)
    for r in rows:
        r["ratio_to_mujoco"] = (r["seconds"] / mujoco_seconds) if (mujoco_seconds and r["seconds"]) else None
    return rows


def inverse_table(hand, t, q, repeats, mj):
    model = hand.model_with_gravity(False)
    v, a = joint_derivatives(t, q)
    rows = [
        {"case": "pinocchio.rnea, Python loop", "seconds": median_seconds(lambda: rnea_batch(model, q, v, a, threads=1), repeats)},
        {"case": "rneaInParallel, 2 threads", "seconds": median_seconds(lambda: rnea_batch(model, q, v, a, threads=2), repeats)},
        {"case": "handdyn.inverse_dynamics (spline derivatives + RNEA)", "seconds": median_seconds(lambda: handdyn.inverse_dynamics(hand, t, q), repeats)},
        {"case": "handdyn.inverse_dynamics, central differences", "seconds": median_seconds(lambda: handdyn.inverse_dynamics(hand, t, q, derivatives="central"), repeats)},
    ]
    if mj is not None:
        import mujoco

        mmodel, order, _ = mj
        data = mujoco.MjData(mmodel)

        def mj_inverse_loop():
            out = np.empty_like(q)
            for k in range(q.shape[0]):
                data.qpos[order], data.qvel[order], data.qacc[order] = q[k], v[k], a[k]
                mujoco.mj_inverse(mmodel, data)
                out[k] = data.qfrc_inverse[order]
            return out

        error = np.abs(mj_inverse_loop() - rnea_batch(model, q, v, a)).max() / np.abs(rnea_batch(model, q, v, a)).max()
        rows.append({"case": f"MuJoCo mj_inverse, Python loop (max rel. diff. to RNEA {error:.1e})",
                     "seconds": median_seconds(mj_inverse_loop, repeats)})
    return rows


def extension_table(hand, t, q, repeats):
    from handdyn.passive import load_passive

    passive = load_passive(hand)
    rows = [
        {"case": "inverse_dynamics with a 10 N pinch force", "seconds": median_seconds(
            lambda: handdyn.inverse_dynamics(hand, t, q, pinch_force=10.0), repeats)},
        {"case": "inverse_dynamics with passive elements", "seconds": median_seconds(
            lambda: handdyn.inverse_dynamics(hand, t, q, passive=passive), repeats)},
    ]
    active = handdyn.inverse_dynamics(hand, t, q, passive=passive)
    v0 = joint_derivatives(t, q)[0][0]
    reference = handdyn.simulate(hand, t, active, q[0], v0, integrator="adaptive", rtol=1e-10, atol=1e-12,
                                 passive=passive).q.values[-1]
    for stride in STRIDES:
        try:
            result = handdyn.simulate(hand, t, active, q[0], v0, stride=stride, passive=passive)
        except handdyn.SimulationError:
            continue
        error = float(np.abs(result.q.values[-1] - reference).max())
        if error <= TOLERANCE:
            rows.append({"case": "simulate, RK4, with passive elements", "stride": stride,
                         "evaluations": result.evaluations, "endpoint_error_rad": error,
                         "seconds": median_seconds(lambda: handdyn.simulate(hand, t, active, q[0], v0, stride=stride,
                                                                            passive=passive), repeats)})
            break
    return rows


def validate_stages(hand, recording: Path, repeats: int):
    from handdyn.markerset import fill_gaps, find_markers
    from handdyn.marker_angles import joint_angles
    from handdyn.recordings import read_recording
    from handdyn.signals import SmoothingSpline
    from pipelines.common import run_dynamics
    from pipelines.validation import (
        RecordingResult, expected_from_angles, initial_velocity, load_config as validation_config,
        write_recording_outputs,
    )

    config = validation_config()
    stages = {}

    def timed(name, fn):
        stages[name] = median_seconds(fn, repeats)
        return fn()

    rec = timed("read Motive CSV", lambda: read_recording(recording))
    markers = timed("find markers, fill gaps", lambda: {n: fill_gaps(rec, x, n) for n, x in find_markers(rec).items()})
    time_ = rec.time - rec.time[0]
    raw = timed("joint angles from markers", lambda: joint_angles(markers, time_))
    smooth = timed("smoothing spline", lambda: SmoothingSpline(time_, raw.values, 0.998, normalize=True)(time_))
    angles = handdyn.TimeSeries(time_, smooth, raw.names, "rad")
    expected = expected_from_angles(hand, angles, "initial", "lateral_pinch")
    v0 = initial_velocity(expected, config["dynamics"])
    stages["RNEA (spline derivatives)"] = median_seconds(lambda: handdyn.inverse_dynamics(hand, expected.time, expected), repeats)
    run = run_dynamics(hand, expected, config["dynamics"], v0)
    stages["ABA simulation (RK4)"] = median_seconds(
        lambda: handdyn.simulate(hand, expected.time, run.torques, expected.values[0], v0), repeats)
    result = RecordingResult(recording.stem, recording, angles, run)
    with tempfile.TemporaryDirectory() as out:
        stages["plots, animation, CSV files"] = median_seconds(lambda: write_recording_outputs(hand, result, Path(out)), 3)
    return stages


def _cohort_trial(path: str) -> float:
    from pipelines.validation import _worker_hand, load_config as validation_config, validate_recording

    result = validate_recording(_worker_hand(None), Path(path), validation_config(), None)
    assert result.ok, result.error
    return result.tmc_pinch_rad


def cohort(trials: int, workers: int) -> float:
    paths = [str(p) for p in sorted((ROOT / "data").glob("*.csv"))]
    tasks = [paths[k % len(paths)] for k in range(trials)]
    start = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as pool:
        list(pool.map(_cohort_trial, tasks, chunksize=8))
    return trials / (time.perf_counter() - start)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "dynamics.json"))
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--trials", type=int, default=1000)
    args = parser.parse_args()

    hand = handdyn.load_hand()
    expected = expected_kinematics(hand, load_config()["kinematics"])
    t, q = expected.time, expected.values
    tau = handdyn.inverse_dynamics(hand, t, q)
    try:
        mj = mujoco_model(hand)
    except ImportError:
        mj = None
        print("mujoco is not installed (pip install 'handdyn[bench]'): MuJoCo rows left out")

    machine = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, pin {pin.__version__}"
    print(f"machine: {machine}\n")
    forward = forward_table(hand, t, q, tau, args.repeats, mj)
    print(f"1. Forward simulation, verification case (15 DOF, {t.size} samples, {t[-1]:.2f} s), end-point error <= {TOLERANCE:g} rad")
    print(f"{'engine':<40} {'setting':<14} {'median [ms]':>11} {'ABA evals':>10} {'error [rad]':>12} {'vs MuJoCo':>10}")
    for r in forward:
        if r["seconds"] is None:
            print(f"{r['engine']:<40} {r['setting']}")
            continue
        ratio = f"{r['ratio_to_mujoco']:.2f}x" if r["ratio_to_mujoco"] else ""
        print(f"{r['engine']:<40} {r['setting']:<14} {1e3 * r['seconds']:>11.1f} {r['evaluations']:>10} "
              f"{r['endpoint_error_rad']:>12.1e} {ratio:>10}")
    inverse = inverse_table(hand, t, q, args.repeats, mj)
    print(f"\n2. Inverse dynamics, {t.size} samples")
    for r in inverse:
        print(f"{r['case']:<80} {1e3 * r['seconds']:>8.2f} ms")
    extensions = extension_table(hand, t, q, args.repeats)
    print("\n5. Extensions (passive elements, pinch force)")
    for r in extensions:
        extra = f" (stride {r['stride']}, {r['evaluations']} ABA calls, error {r['endpoint_error_rad']:.1e} rad)" if "stride" in r else ""
        print(f"{r['case']:<60} {1e3 * r['seconds']:>8.1f} ms{extra}")
    stages = validate_stages(hand, ROOT / "data" / "subject1.csv", args.repeats)
    print("\n3. handdyn validate, one sample recording (600 frames), by stage")
    for name, seconds in stages.items():
        print(f"{name:<40} {1e3 * seconds:>8.1f} ms")
    print(f"{'total':<40} {1e3 * sum(stages.values()):>8.1f} ms")
    throughput = {workers: cohort(args.trials, workers) for workers in (1, 2)}
    print(f"\n4. Cohort of {args.trials} trials (compute only): "
          + ", ".join(f"{w} worker{'s' if w > 1 else ''}: {r:.1f} trials/s" for w, r in throughput.items()))
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({
        "machine": machine, "forward": forward, "inverse": inverse, "validate_stages_s": stages,
        "cohort_trials_per_s": throughput, "trials": args.trials, "extensions": extensions,
    }, indent=2))
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
