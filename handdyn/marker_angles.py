"""Joint angles from the paper's markers (section "Experimental setup", after Barroso).

Index finger (markers RSP, IMCP, IPIP, IDIP, IE delimit its metacarpal and phalanges):
    index_mcp = angle between RSP->IMCP and IMCP->IPIP
    index_pip = angle between IMCP->IPIP and IPIP->IDIP
    index_dip = angle between IPIP->IDIP and IDIP->IE
Thumb (B = midpoint of TMCD and TMCV, the centre of the thumb base):
    thumb_mcp = angle between B->TMCP and TMCP->TIP
    thumb_ip  = angle between TMCP->TIP and TIP->TE
Each angle is measured in the plane of the three points that delimit the joint: for segments u
(proximal) and w (distal), theta = atan2(|u x w|, u . w), the rotation that takes u's direction
to w's. Sign: flexion positive, i.e. theta > 0 when u x w points along the joint's flexion axis,
taken as the radial direction USP->RSP for the index and the dorsal-to-ventral direction
TMCD->TMCV for the thumb. A straight digit reads 0.

Thumb TMC abduction/adduction (Barroso's local frame, the paper's Fig. 6c): origin B;
z = unit(TMCV - TMCD); x = unit(unit(RSP - B) x z); y = x x z. V1 = TMCP - B is the direction of
the first metacarpal, and the angle of its projection on the zx plane, measured from z toward x,
is thumb_tmc = atan2(V1 . x, V1 . z). With the palm facing +z, x points ulnarly, so the angle
grows as the thumb adducts toward the index (positive, as the model's thumb_tmc). Its zero is
the z axis, not the rest pose: the validation normalises every angle to the model's range.

All positions in [m], shape (N, 3); angles in [rad], shape (N,).
"""

from __future__ import annotations

import numpy as np

from handdyn.timeseries import TimeSeries

MEASURED_JOINTS = ("thumb_tmc", "thumb_mcp", "thumb_ip", "index_mcp", "index_pip", "index_dip")


def _unit(v: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):  # coincident markers: NaN, reported later
        return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", a, b)


def segment_angle(start: np.ndarray, joint: np.ndarray, end: np.ndarray, flexion_axis: np.ndarray) -> np.ndarray:
    """Signed angle at ``joint`` between start->joint and joint->end, in their plane, in [rad]."""
    u, w = joint - start, end - joint
    normal = np.cross(u, w)
    sign = np.where(_dot(normal, flexion_axis) < 0, -1.0, 1.0)
    return sign * np.arctan2(np.linalg.norm(normal, axis=1), _dot(u, w))


def tmc_angle(tmcd: np.ndarray, tmcv: np.ndarray, rsp: np.ndarray, tmcp: np.ndarray) -> np.ndarray:
    """Barroso's TMC abduction/adduction angle, in [rad] (module docstring)."""
    base = 0.5 * (tmcd + tmcv)
    z = _unit(tmcv - tmcd)
    x = _unit(np.cross(_unit(rsp - base), z))
    v1 = tmcp - base
    return np.arctan2(_dot(v1, x), _dot(v1, z))


def joint_angles(markers: dict[str, np.ndarray], time: np.ndarray) -> TimeSeries:
    """The six measured joint angles (thumb TMC, MCP, IP; index MCP, PIP, DIP) from the markers."""
    m = markers
    radial = m["RSP"] - m["USP"]
    ventral = m["TMCV"] - m["TMCD"]
    base = 0.5 * (m["TMCD"] + m["TMCV"])
    angles = np.column_stack([
        tmc_angle(m["TMCD"], m["TMCV"], m["RSP"], m["TMCP"]),
        segment_angle(base, m["TMCP"], m["TIP"], ventral),
        segment_angle(m["TMCP"], m["TIP"], m["TE"], ventral),
        segment_angle(m["RSP"], m["IMCP"], m["IPIP"], radial),
        segment_angle(m["IMCP"], m["IPIP"], m["IDIP"], radial),
        segment_angle(m["IPIP"], m["IDIP"], m["IE"], radial),
    ])
    return TimeSeries(time, angles, MEASURED_JOINTS, "rad")
