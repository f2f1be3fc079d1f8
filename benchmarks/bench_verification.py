"""Time the verification case (15 DOF, 4300 samples over 10.37 s): inverse dynamics and forward
simulation, median of repeated runs in one process. Prints a table and writes JSON.

Run: make bench   (or: python benchmarks/bench_verification.py [--out FILE.json])
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time

import numpy as np

import handdyn
from handdyn.dynamics import joint_derivatives, rnea_batch
from pipelines.verification import expected_kinematics, load_config


def median_seconds(fn, repeats: int) -> float:
    fn()  # warm up
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - start)
    return statistics.median(samples)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="benchmarks/results/verification.json")
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()

    hand = handdyn.load_hand()
    expected = expected_kinematics(hand, load_config()["kinematics"])
    t, q = expected.time, expected.values
    v, a = joint_derivatives(t, q)
    tau = handdyn.inverse_dynamics(hand, t, q)
    reference = handdyn.simulate(hand, t, tau, q[0], v[0], integrator="adaptive", rtol=1e-12, atol=1e-14)

    rows = []

    def record(name, fn, result_q=None, evaluations=None):
        seconds = median_seconds(fn, args.repeats)
        error = None if result_q is None else float(np.abs(result_q[-1] - reference.q.values[-1]).max())
        rows.append({"case": name, "seconds": seconds, "evaluations": evaluations, "endpoint_error_rad": error})

    model = hand.model_with_gravity(False)
    record("RNEA, 4300 samples, Python loop", lambda: rnea_batch(model, q, v, a, threads=1))
    record("RNEA, 4300 samples, rneaInParallel (2 threads)", lambda: rnea_batch(model, q, v, a, threads=2))
    record("inverse_dynamics (spline derivatives + RNEA)", lambda: handdyn.inverse_dynamics(hand, t, q))
    for integrator, kwargs in (("rk4", {}), ("adaptive", {"rtol": 1e-8, "atol": 1e-10})):
        result = handdyn.simulate(hand, t, tau, q[0], v[0], integrator=integrator, **kwargs)
        record(
            f"simulate, {integrator} {kwargs or '(sample step)'}",
            lambda: handdyn.simulate(hand, t, tau, q[0], v[0], integrator=integrator, **kwargs),
            result.q.values, result.evaluations,
        )

    machine = f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    print(f"verification case: 15 DOF, {t.size} samples over {t[-1]:.2f} s; {machine}")
    print(f"{'case':<52} {'median [ms]':>12} {'ABA evals':>10} {'end-point err [rad]':>20}")
    for r in rows:
        evals = "" if r["evaluations"] is None else str(r["evaluations"])
        err = "" if r["endpoint_error_rad"] is None else f"{r['endpoint_error_rad']:.1e}"
        print(f"{r['case']:<52} {1e3 * r['seconds']:>12.2f} {evals:>10} {err:>20}")
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as handle:
        json.dump({"machine": machine, "rows": rows}, handle, indent=2)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
