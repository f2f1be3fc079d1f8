"""Numbers typed from the paper, the tests' independent reference (not read from the package)."""

import math

# Table 1: segment -> (length D [mm], centre of mass from the base Dcm [mm], diameter d [mm], mass M [g])
TABLE1 = {
    "thumb_metacarpal": (35.3, 17.7, 18.5, 68.8),
    "thumb_proximal": (21.2, 6.4, 12.1, 24.1),
    "thumb_distal": (22.2, 7.5, 10.5, 13.3),
    "index_metacarpal": (54.5, 25.4, 5.7, 11.8),
    "index_proximal": (29.3, 9.7, 12.8, 42.5),
    "index_middle": (19.3, 6.3, 10.6, 16.1),
    "index_distal": (17.7, 5.2, 6.2, 8.5),
    "middle_metacarpal": (57.7, 28.5, 7.3, 11.7),
    "middle_proximal": (27.8, 9.5, 12.6, 33.8),
    "middle_middle": (20.3, 6.3, 10.5, 18.0),
    "middle_distal": (22.5, 8.0, 9.1, 11.1),
    "ring_metacarpal": (48.9, 22.3, 6.5, 10.2),
    "ring_proximal": (32.6, 14.0, 12.1, 29.4),
    "ring_middle": (14.5, 4.6, 9.6, 13.8),
    "ring_distal": (23.8, 12.1, 7.7, 9.4),
    "small_metacarpal": (40.4, 20.2, 5.4, 5.8),
    "small_proximal": (22.3, 10.3, 10.4, 18.6),
    "small_middle": (16.8, 6.8, 9.3, 10.2),
    "small_distal": (15.7, 5.7, 8.6, 4.5),
}

JOINTS = [
    "thumb_tmc", "thumb_mcp", "thumb_ip", "index_mcp", "index_pip", "index_dip",
    "middle_mcp", "middle_pip", "middle_dip", "ring_mcp", "ring_pip", "ring_dip",
    "small_mcp", "small_pip", "small_dip",
]

DIGIT_SEGMENTS = {
    "thumb": ["thumb_metacarpal", "thumb_proximal", "thumb_distal"],
    **{f: [f"{f}_proximal", f"{f}_middle", f"{f}_distal"] for f in ("index", "middle", "ring", "small")},
}

# The lateral pinch posture, degrees ("Inputs of the torque equations").
PINCH_THUMB_DEG = (12.6, 21.0, 9.2)
PINCH_FINGER_DEG = (68.8, 68.8, 57.3)


def si(segment):
    """(D [m], Dcm [m], M [kg], I about the flexion axis through the CoM [kg m^2]) of a segment:
    the paper's solid cylinder, I = M (3 r^2 + D^2) / 12."""
    length, com, diameter, mass = TABLE1[segment]
    length, com, r, mass = length * 1e-3, com * 1e-3, diameter * 0.5e-3, mass * 1e-3
    return length, com, mass, mass * (3 * r * r + length * length) / 12.0


def pinch_posture_rad():
    return [math.radians(v) for v in PINCH_THUMB_DEG + PINCH_FINGER_DEG * 4]

#: Table 2 of the paper (model verification): end-point difference of the final position [%] and
#: the correlation coefficient, per joint.
TABLE2 = {
    "thumb_tmc": (7.211, 1.000), "thumb_mcp": (3.503, 0.9997), "thumb_ip": (3.7976, 0.9976),
    "index_mcp": (0.6137, 1.0000), "index_pip": (1.5724, 1.0000), "index_dip": (2.0581, 0.9999),
    "middle_mcp": (0.1521, 1.0000), "middle_pip": (0.5421, 1.0000), "middle_dip": (2.3339, 0.9998),
    "ring_mcp": (0.0727, 1.0000), "ring_pip": (1.3674, 1.0000), "ring_dip": (3.35, 0.9997),
    "small_mcp": (0.1522, 1.0000), "small_pip": (0.3025, 1.0000), "small_dip": (1.6206, 0.9999),
}
