"""The paper's marker set, found in a recording by name, and short occlusion gaps filled.

Markers (paper, section "Experimental setup"): index extremity IE, index DIP IDIP, index PIP IPIP,
index MCP IMCP, thumb extremity TE, thumb IP TIP, thumb MCP TMCP, trapeziometacarpal dorsal TMCD
and ventral TMCV, radial styloid process RSP, ulnar styloid process USP.

A label matches a marker name when they are equal ignoring case and any ``Asset:`` prefix
(``Hand:ie`` is IE). A lab whose labels differ writes a TOML mapping::

    [markers]
    IE = "R_IndexTip"       # paper name = this lab's label
    TMCD = "Thumb_Base_Dorsal"

``markers.toml`` next to the recordings is used when no other file is given.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from handdyn.errors import InputError
from handdyn.recordings import Recording

PAPER_MARKERS: tuple[str, ...] = ("IE", "IDIP", "IPIP", "IMCP", "TE", "TIP", "TMCP", "TMCD", "TMCV", "RSP", "USP")
MAPPING_FILE = "markers.toml"
DEFAULT_MAX_GAP = 10  # frames


def _key(label: str) -> str:
    return label.rsplit(":", 1)[-1].strip().casefold()


def load_mapping(path: str | Path) -> dict[str, str]:
    """A marker mapping file: paper marker name -> the lab's label."""
    path = Path(path)
    try:
        table = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputError("no such marker mapping file", path=str(path)) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise InputError(f"not valid TOML ({error})", path=str(path)) from None
    section = table.get("markers")
    if not isinstance(section, dict):
        raise InputError("expected a [markers] table of NAME = \"label\" entries", path=str(path))
    mapping = {}
    for name, label in section.items():
        if name.upper() not in PAPER_MARKERS:
            raise InputError(f"unknown marker '{name}': expected one of {', '.join(PAPER_MARKERS)}", path=str(path), field=name)
        if not isinstance(label, str):
            raise InputError("expected a label (a string)", path=str(path), field=name)
        mapping[name.upper()] = label
    return mapping


def resolve_mapping(explicit: str | Path | None, folder: str | Path) -> dict[str, str] | None:
    """The mapping to use: the file given, else ``markers.toml`` in ``folder`` if there is one."""
    path = Path(explicit) if explicit else Path(folder) / MAPPING_FILE
    return load_mapping(path) if (explicit or path.is_file()) else None


def find_markers(
    recording: Recording, mapping: dict[str, str] | None = None, names=PAPER_MARKERS
) -> dict[str, np.ndarray]:
    """Positions (N, 3) in [m] of each marker in ``names``, found by (mapped) label."""
    mapping = mapping or {}
    by_key: dict[str, list[str]] = {}
    for label in recording.markers:
        by_key.setdefault(_key(label), []).append(label)
    found = {}
    for name in names:
        wanted = mapping.get(name, name)
        labels = by_key.get(_key(wanted), [])
        if not labels:
            have = ", ".join(recording.markers) or "none"
            raise InputError(
                f"marker {name} not found (looked for label '{wanted}'; the recording has: {have})",
                path=str(recording.path),
            )
        if len(labels) > 1:
            raise InputError(f"marker {name} matches several labels: {', '.join(labels)}", path=str(recording.path))
        found[name] = recording.markers[labels[0]]
    return found


def _runs(missing: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) index ranges of consecutive True values."""
    edges = np.diff(np.concatenate([[0], missing.astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def fill_gaps(
    recording: Recording, positions: np.ndarray, marker: str, max_gap: int = DEFAULT_MAX_GAP
) -> np.ndarray:
    """Fill occlusion gaps of at most ``max_gap`` frames.

    Interior gaps: a cubic spline through all the marker's visible frames, per coordinate. Gaps
    at the start or end of the recording: the nearest visible position (a spline would
    extrapolate). A longer gap raises an InputError naming the marker and the frames.
    """
    missing = ~np.all(np.isfinite(positions), axis=1)
    if not missing.any():
        return positions
    if missing.all():
        raise InputError(f"marker {marker} is never visible", path=str(recording.path))
    frames = recording.frames
    for start, stop in _runs(missing):
        if stop - start > max_gap:
            raise InputError(
                f"marker {marker} is missing for {stop - start} frames ({frames[start]:g}-{frames[stop - 1]:g}), "
                f"more than the {max_gap} allowed",
                path=str(recording.path),
            )
    filled = positions.copy()
    visible = np.flatnonzero(~missing)
    spline = CubicSpline(recording.time[visible], positions[visible], axis=0)
    interior = missing.copy()
    interior[: visible[0]] = False
    interior[visible[-1] + 1:] = False
    filled[interior] = spline(recording.time[interior])
    filled[: visible[0]] = positions[visible[0]]
    filled[visible[-1] + 1:] = positions[visible[-1]]
    return filled
