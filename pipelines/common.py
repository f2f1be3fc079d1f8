"""Steps shared by the verification and the validation: expected angles -> RNEA -> ABA -> files."""

from __future__ import annotations

import time as clock
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from handdyn.dynamics import SimulationResult, inverse_dynamics, simulate
from handdyn.errors import InputError
from handdyn.hand import Hand
from handdyn.metrics import JointMetrics, compare, write_metrics_csv
from handdyn.timeseries import TimeSeries


def load_toml(name: str, path: str | Path | None = None) -> dict:
    """A pipeline's parameters: the packaged ``pipelines/NAME`` unless ``path`` is given.

    A user's file holds what it changes: every field it has must be of the packaged one's kind,
    and the fields it leaves out keep the packaged values.
    """
    default = tomllib.loads(resources.files("pipelines").joinpath(name).read_text())
    if path is None:
        return default
    path = Path(path)
    try:
        config = tomllib.loads(path.read_text())
    except (FileNotFoundError, IsADirectoryError):
        raise InputError("no such file", path=str(path)) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise InputError(f"not valid TOML ({error})", path=str(path)) from None
    _check_like(config, default, str(path), "")
    return config


def _kind(value) -> str:
    if isinstance(value, bool):
        return "true or false"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "a list"
    return "a table"


def _check_like(config: dict, default: dict, where: str, prefix: str) -> None:
    for key, value in default.items():
        field = f"{prefix}{key}"
        if key not in config:
            config[key] = value
            continue
        if _kind(config[key]) != _kind(value):
            raise InputError(f"expected {_kind(value)}, got {config[key]!r}", path=where, field=field)
        if isinstance(value, dict):
            _check_like(config[key], value, where, f"{field}.")
        elif isinstance(value, list) and value and all(_kind(v) == "a number" for v in value):
            if len(config[key]) != len(value) or any(_kind(v) != "a number" for v in config[key]):
                raise InputError(f"expected {len(value)} numbers, got {config[key]!r}", path=where, field=field)


@dataclass(frozen=True)
class DynamicsRun:
    """Torques of an expected motion and the simulation they drive, compared."""

    expected: TimeSeries
    torques: TimeSeries
    simulation: SimulationResult
    metrics: list[JointMetrics]
    seconds: dict[str, float]


def run_dynamics(hand: Hand, expected: TimeSeries, dynamics: dict, v0: np.ndarray | None = None) -> DynamicsRun:
    """RNEA torques of ``expected``, ABA simulation from its first sample (at ``v0``, default rest),
    and the paper's metrics. ``dynamics``: the [dynamics] table of a pipeline TOML."""
    seconds = {}
    start = clock.perf_counter()
    torques = inverse_dynamics(
        hand, expected.time, expected, gravity=dynamics["gravity"], derivatives=dynamics["derivatives"]
    )
    seconds["inverse dynamics (RNEA)"] = clock.perf_counter() - start
    start = clock.perf_counter()
    simulation = simulate(
        hand, torques.time, torques, expected.values[0], v0, gravity=dynamics["gravity"],
        integrator=dynamics["integrator"], interpolation=dynamics["interpolation"],
        substeps=dynamics["substeps"],
    )
    seconds["forward simulation (ABA)"] = clock.perf_counter() - start
    lower, upper = hand.limits
    limits = {name: (lower[k], upper[k]) for k, name in enumerate(hand.joint_names)}
    return DynamicsRun(expected, torques, simulation, compare(expected, simulation.q, limits), seconds)


def write_dynamics_files(run: DynamicsRun, out: Path) -> list[Path]:
    """expected.csv, torques.csv, simulated.csv and metrics.csv (design §3), each atomically."""
    out.mkdir(parents=True, exist_ok=True)
    run.expected.write_csv(out / "expected.csv")
    run.torques.write_csv(out / "torques.csv")
    run.simulation.q.write_csv(out / "simulated.csv")
    write_metrics_csv(run.metrics, out / "metrics.csv")
    return [out / n for n in ("expected.csv", "torques.csv", "simulated.csv", "metrics.csv")]
