"""ABA undoes RNEA, and forward simulation obeys physics (energy, closed-form motion)."""

import numpy as np
import pinocchio as pin
import pytest
from conftest import example_robot_data_urdf

import handdyn


def smooth_motion(hand, n=2001, duration=2.0):
    """A smooth motion from rest at q = 0 to the lateral pinch posture (a minimum-jerk profile)."""
    t = np.linspace(0.0, duration, n)
    s = t / duration
    profile = 10 * s**3 - 15 * s**4 + 6 * s**5
    return t, np.outer(profile, hand.posture("lateral_pinch"))


@pytest.mark.parametrize("integrator", ["rk4", "adaptive"])
@pytest.mark.parametrize("interpolation", ["akima", "linear"])
def test_simulating_rnea_torques_returns_the_trajectory(hand, integrator, interpolation):
    t, q = smooth_motion(hand)
    tau = handdyn.inverse_dynamics(hand, t, q)
    result = handdyn.simulate(hand, t, tau, integrator=integrator, interpolation=interpolation)
    assert result.q.names == hand.joint_names and result.q.unit == "rad"
    assert result.evaluations > 0
    tolerance = 1e-6 if interpolation == "akima" else 2e-4
    assert np.abs(result.q.values - q).max() < tolerance * np.abs(q).max()


def test_rk4_counts_four_evaluations_per_step(hand):
    t, q = smooth_motion(hand, n=101)
    tau = handdyn.inverse_dynamics(hand, t, q)
    assert handdyn.simulate(hand, t, tau, integrator="rk4").evaluations == 4 * 100
    assert handdyn.simulate(hand, t, tau, integrator="rk4", substeps=3).evaluations == 4 * 300


def test_energy_is_conserved_without_torques_with_gravity(hand):
    """Zero torque under gravity: kinetic + potential energy stays constant (integrator accuracy)."""
    model = hand.model_with_gravity(True)
    data = model.createData()
    t = np.linspace(0.0, 1.0, 2001)
    q0 = hand.posture("lateral_pinch")
    result = handdyn.simulate(hand, t, np.zeros((t.size, 15)), q0, gravity=True, integrator="adaptive")
    energy = []
    for q, v in zip(result.q.values[::100], result.v.values[::100]):
        energy.append(pin.computeKineticEnergy(model, data, q, v) + pin.computePotentialEnergy(model, data, q))
    swing = pin.computePotentialEnergy(model, data, q0) - min(
        pin.computePotentialEnergy(model, data, q) for q in result.q.values)
    assert swing > 1e-4  # the hand really falls
    assert np.ptp(energy) < 1e-8 * swing


def test_constant_torque_on_a_single_joint_gives_the_closed_form_rotation(hand):
    """Only the last DIP moves under a constant torque: theta = tau t^2 / (2 I_about_axis)."""
    t = np.linspace(0.0, 0.5, 501)
    tau = np.zeros((t.size, 15))
    tau[:, 14] = 1e-5
    length, com, diameter, mass = 15.7e-3, 5.7e-3, 8.6e-3, 4.5e-3  # Table 1, small distal
    inertia = mass * (3 * (diameter / 2) ** 2 + length**2) / 12 + mass * com**2
    # Hold the other joints with the torques that keep them at rest: their reaction torques.
    q = np.zeros((t.size, 15))
    q[:, 14] = 1e-5 * t**2 / (2 * inertia)
    held = handdyn.inverse_dynamics(hand, t, q)
    assert held.values[:, 14] == pytest.approx(1e-5, rel=1e-6)
    result = handdyn.simulate(hand, t, held, integrator="rk4")
    assert result.q.values[-1, 14] == pytest.approx(q[-1, 14], rel=1e-8)
    assert np.abs(result.q.values[:, :14]).max() < 1e-8  # the other joints stay at rest


def test_double_pendulum_of_example_robot_data_conserves_energy():
    """The tools take any URDF: a second model from example-robot-data."""
    pendulum = handdyn.load_hand(example_robot_data_urdf("double_pendulum_description/urdf/double_pendulum_simple.urdf"))
    model = pendulum.model_with_gravity(True)
    data = model.createData()
    t = np.linspace(0.0, 2.0, 4001)
    q0 = np.array([1.0, -0.5])
    result = handdyn.simulate(pendulum, t, np.zeros((t.size, 2)), q0, gravity=True, integrator="rk4", substeps=2)
    e = [pin.computeKineticEnergy(model, data, q, v) + pin.computePotentialEnergy(model, data, q)
         for q, v in zip(result.q.values, result.v.values)]
    drop = pin.computePotentialEnergy(model, data, q0) - pin.computePotentialEnergy(model, data, np.zeros(2))
    assert np.ptp(e) < 1e-6 * abs(drop)
    torques = handdyn.inverse_dynamics(pendulum, t, result.q.values, gravity=True)
    assert np.abs(torques.values[5:-5]).max() < 1e-4  # free fall: RNEA of it needs no torque


def test_divergence_stops_with_a_clear_error(hand):
    t = np.linspace(0.0, 1.0, 11)
    tau = np.full((t.size, 15), 1e300)
    with pytest.raises(handdyn.SimulationError, match="diverged: .* at t ="):
        handdyn.simulate(hand, t, tau)


def test_bad_inputs_raise_input_errors(hand):
    t = np.linspace(0.0, 1.0, 10)
    with pytest.raises(handdyn.InputError, match="strictly increasing"):
        handdyn.inverse_dynamics(hand, t[::-1], np.zeros((10, 15)))
    with pytest.raises(handdyn.InputError, match="at least 6"):
        handdyn.inverse_dynamics(hand, t[:4], np.zeros((4, 15)))
    with pytest.raises(handdyn.InputError, match="shape"):
        handdyn.simulate(hand, t, np.zeros((10, 3)))
    bad = np.zeros((10, 15))
    bad[3, 2] = np.nan
    with pytest.raises(handdyn.InputError, match="not finite"):
        handdyn.inverse_dynamics(hand, t, bad)


def test_rk4_with_a_stride_steps_over_samples_and_interpolates_between(hand):
    t, q = smooth_motion(hand, n=2001)
    tau = handdyn.inverse_dynamics(hand, t, q)
    fine = handdyn.simulate(hand, t, tau, integrator="rk4")
    coarse = handdyn.simulate(hand, t, tau, integrator="rk4", stride=8)
    assert coarse.evaluations == 4 * 250 + 1 + 4 * 125  # the run, its dense end, the check at twice the stride
    assert coarse.error_estimate < 1e-6
    assert np.abs(coarse.q.values - fine.q.values).max() < 1e-6
    assert np.abs(coarse.v.values - fine.v.values).max() < 1e-5
    with pytest.raises(handdyn.InputError, match="one of them 1"):
        handdyn.simulate(hand, t, tau, integrator="rk4", stride=2, substeps=2)
