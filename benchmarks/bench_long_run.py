"""Memory of a long batch: ``handdyn validate`` over N recordings (the sample recordings, linked
N/6 times each), sampling the resident memory of the whole process tree twice a second.

    python benchmarks/bench_long_run.py [--recordings 1000] [--jobs 2]

Prints the peak and the resident memory after each tenth of the batch (flat memory: the later
tenths are no larger than the first), and writes benchmarks/results/long_run.json.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def tree_rss_mb(pid: int) -> float:
    """Resident memory of a process and all its descendants, in MB (Linux /proc)."""
    children = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
                children.setdefault(int(fields[1]), []).append(int(entry))
            except (OSError, IndexError):
                pass
    total, stack = 0, [pid]
    while stack:
        p = stack.pop()
        try:
            for line in Path(f"/proc/{p}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1])
        except OSError:
            pass
        stack.extend(children.get(p, []))
    return total / 1024


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--recordings", type=int, default=1000)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    samples = sorted((ROOT / "data").glob("*.csv"))
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "cohort"
        data.mkdir()
        for k in range(args.recordings):
            (data / f"r{k:05d}.csv").symlink_to(samples[k % len(samples)])
        start = time.perf_counter()
        process = subprocess.Popen(
            [sys.executable, "-m", "handdyn", "validate", str(data), "--out", str(Path(tmp) / "out"),
             "--jobs", str(args.jobs)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        trace, done = [], [0]

        def sample():
            while process.poll() is None:
                trace.append((time.perf_counter() - start, done[0], tree_rss_mb(process.pid)))
                time.sleep(0.5)

        sampler = threading.Thread(target=sample)
        sampler.start()
        for line in process.stdout:
            if line.startswith("["):
                done[0] += 1
        process.wait()
        sampler.join()
        seconds = time.perf_counter() - start
    peak = max(rss for _, _, rss in trace)
    by_tenth = []
    for tenth in range(1, 11):
        within = [rss for _, n, rss in trace if (tenth - 1) * args.recordings / 10 <= n < tenth * args.recordings / 10]
        by_tenth.append(max(within) if within else None)
    print(f"{args.recordings} recordings, {args.jobs} jobs: {seconds:.0f} s, exit code {process.returncode}")
    print(f"peak resident memory of the process tree: {peak:.0f} MB")
    print("peak per tenth of the batch [MB]: " + ", ".join(f"{v:.0f}" if v else "-" for v in by_tenth))
    out = ROOT / "benchmarks" / "results" / "long_run.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"recordings": args.recordings, "jobs": args.jobs, "seconds": seconds,
                               "peak_rss_mb": peak, "peak_rss_mb_by_tenth": by_tenth}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
