"""handdyn: biomechanics of the human hand on Pinocchio.

The hand model (:func:`load_hand`), inverse dynamics (:func:`inverse_dynamics`, RNEA) and forward
simulation (:func:`simulate`, ABA) over time series. SI units throughout: m, kg, s, rad, N m.
"""

from handdyn.dynamics import SimulationResult, inverse_dynamics, simulate, simulate_many
from handdyn.errors import HanddynError, InputError, SimulationError
from handdyn.hand import Hand, load_hand
from handdyn.parameters import DIGIT_JOINTS, DIGITS, JOINT_NAMES
from handdyn.timeseries import TimeSeries, read_csv

__all__ = [
    "DIGITS",
    "DIGIT_JOINTS",
    "JOINT_NAMES",
    "Hand",
    "HanddynError",
    "InputError",
    "SimulationError",
    "SimulationResult",
    "TimeSeries",
    "inverse_dynamics",
    "load_hand",
    "read_csv",
    "simulate",
    "simulate_many",
]
