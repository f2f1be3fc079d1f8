"""The pipelines' parameters as frozen dataclasses, read and checked once from their TOML files.

``load_validation_config`` and ``load_verification_config`` read the packaged
``pipelines/validation.toml`` and ``verification.toml`` (or a user's file holding what it
changes, checked against the packaged one by :func:`handdyn.pipelines.common.load_toml`) into
the classes below. Nothing changes them afterwards: the command line's options make a new one
with :func:`dataclasses.replace` (see :func:`with_changes`), so the configuration that ran is the
one that was reported and fingerprinted. Field names are the TOML's; units are in the names.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from handdyn.errors import InputError


class Table(Mapping):
    """An open TOML table (names of the user's choosing), read-only; unlike MappingProxyType it
    pickles, so a configuration travels to worker processes."""

    def __init__(self, items: dict):
        self._items = dict(items)

    def __getitem__(self, key):
        return self._items[key]

    def __iter__(self):
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __repr__(self) -> str:
        return f"Table({self._items!r})"


@dataclass(frozen=True)
class Processing:
    """[processing] of validation.toml: from markers to the expected motion."""

    protocol: str
    side: str
    accept_implausible: bool
    smoothing_hz: float
    method: str
    scaled: bool
    max_gap_frames: int
    smoothing_p: float
    normalize_abscissa: bool
    from_posture: str
    to_posture: str


@dataclass(frozen=True)
class Output:
    export: str
    muscles: bool


@dataclass(frozen=True)
class Dynamics:
    """[dynamics]: the inverse dynamics and the simulation that follows it."""

    gravity: bool
    derivatives: str
    integrator: str
    interpolation: str
    substeps: int


@dataclass(frozen=True)
class ValidationDynamics(Dynamics):
    """The validation's [dynamics]: with the simulation's initial state (``expected`` or ``rest``)."""

    start: str


@dataclass(frozen=True)
class Plausibility:
    ranges_deg: Mapping[str, tuple[float, ...]]
    outside_fraction: float
    segment_spread: float
    max_angular_speed_rad_s: float
    ill_conditioned_fraction: float
    hand_size_ratio: tuple[float, ...]
    min_motion_deg: float
    motion_to_noise: float
    motion_window_s: float
    smoothing_keeps: float


@dataclass(frozen=True)
class Literature:
    barroso_mean_sd: tuple[float, ...]
    leon_range: tuple[float, ...]


@dataclass(frozen=True)
class Table3:
    r_min: float
    r_max: float
    difference_min_percent: float
    difference_max_percent: float
    difference_mean_percent: float


@dataclass(frozen=True)
class Table4:
    seconds: tuple[float, ...]
    tmc_pinch_rad: tuple[float, ...]


@dataclass(frozen=True)
class ValidationPaper:
    table3: Table3
    table4: Table4


@dataclass(frozen=True)
class ValidationConfig:
    processing: Processing
    output: Output
    dynamics: ValidationDynamics
    plausibility: Plausibility
    literature: Literature
    paper: ValidationPaper


@dataclass(frozen=True)
class Reading:
    """One reading of the paper's recipe for the verification signal ([kinematics.readings.*])."""

    description: str
    plateau_samples: int
    append: bool
    amplitude: float
    meet_plateaus: bool


@dataclass(frozen=True)
class Kinematics:
    reading: str
    samples: int
    duration_s: float
    start_level: float
    end_level: float
    steepness: float
    shift_s: float
    smoothing_p: float
    from_posture: str
    to_posture: str
    readings: Mapping[str, Reading]


@dataclass(frozen=True)
class MotionviewRun:
    inertia: str
    start: str
    integrator: str


@dataclass(frozen=True)
class VerificationPaper:
    table2: Mapping[str, tuple[float, ...]]


@dataclass(frozen=True)
class VerificationConfig:
    kinematics: Kinematics
    dynamics: Dynamics
    motionview: MotionviewRun
    paper: VerificationPaper


def _convert(kind, value, field: str):
    """``value`` (from TOML) as the annotated type ``kind``: dataclasses from tables, read-only
    mappings from open tables, tuples from lists."""
    origin = typing.get_origin(kind)
    if dataclasses.is_dataclass(kind):
        return build(kind, value, field)
    if origin is Mapping or origin is typing.Mapping:
        _, item = typing.get_args(kind)
        return Table({key: _convert(item, v, f"{field}.{key}") for key, v in value.items()})
    if origin is tuple:
        return tuple(float(v) for v in value)
    if kind is float:
        return float(value)
    if kind is int and not isinstance(value, bool):
        return int(value)
    return value


def build(cls, table: Mapping, field: str = ""):
    """An instance of the frozen dataclass ``cls`` from a TOML table already checked against the
    packaged file (so a field it lacks is a defect of the packaged file or of ``cls``)."""
    hints = typing.get_type_hints(cls)
    values = {}
    for spec in dataclasses.fields(cls):
        name = f"{field}.{spec.name}" if field else spec.name
        if spec.name in table:
            values[spec.name] = _convert(hints[spec.name], table[spec.name], name)
        elif spec.default is dataclasses.MISSING:
            raise InputError(f"missing field, expected {hints[spec.name]}", field=name)
    unknown = set(table) - {spec.name for spec in dataclasses.fields(cls)}
    if unknown:
        raise InputError(f"unknown field, expected one of {', '.join(f.name for f in dataclasses.fields(cls))}",
                         field=f"{field}.{sorted(unknown)[0]}" if field else sorted(unknown)[0])
    return cls(**values)


def as_dict(config):
    """The configuration as plain dicts, lists and numbers (for fingerprints and reports)."""
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        return {spec.name: as_dict(getattr(config, spec.name)) for spec in dataclasses.fields(config)}
    if isinstance(config, Mapping):
        return {key: as_dict(value) for key, value in config.items()}
    if isinstance(config, tuple):
        return [as_dict(value) for value in config]
    return config


def with_changes(config, **changes):
    """A copy of ``config`` with fields of its sections replaced: ``section__field=value``
    (``None`` values are left out, as an option the command line did not get)."""
    sections: dict[str, dict] = {}
    for key, value in changes.items():
        if value is None:
            continue
        section, _, name = key.partition("__")
        sections.setdefault(section, {})[name] = value
    return dataclasses.replace(config, **{section: dataclasses.replace(getattr(config, section), **fields)
                                          for section, fields in sections.items()})


def load_validation_config(path: str | Path | None = None) -> ValidationConfig:
    """validation.toml (or the user's file ``path`` over it), checked and frozen."""
    from handdyn.pipelines.common import load_toml

    return build(ValidationConfig, load_toml("validation.toml", path))


def load_verification_config(path: str | Path | None = None) -> VerificationConfig:
    """verification.toml (or the user's file ``path`` over it), checked and frozen."""
    from handdyn.pipelines.common import load_toml

    return build(VerificationConfig, load_toml("verification.toml", path))
