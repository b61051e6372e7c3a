"""The term families of the cable model: each Jacobian against finite differences, the
statics against the potential energy and virtual work, the approach signs, the JSON."""

from __future__ import annotations

import numpy as np
import pytest

from station.errors import StationError
from station.model.data import PoseData
from station.model.kinematics import Geometry
from station.model.measurement import CableModel
from station.model.parameters import ANCHOR, CABLE_ZERO, HOOK, N_PARAMETERS, ParameterLayout
from station.model.terms import families
from station.model.terms.model import TermModel, cable_model
from station.model.terms.statics import GRAVITY_M_S2, Loads, joint_torques_nm, link_transforms
from station.model.terms.termset import TermSet
from station.robots import load_robot

ROBOT = load_robot("irb120")
LAYOUT = ParameterLayout.for_robot(ROBOT)
ANCHOR_MM = np.array([400.0, -300.0, 0.0])
HOOK_MM = np.array([25.0, 0.0, 45.0])
LOADS = Loads(ROBOT.masses, 0.3, (15.0, 0.0, 30.0), (2.5, 5.0), (100.0, 1000.0))


@pytest.fixture(scope="module")
def poses() -> PoseData:
    rng = np.random.default_rng(3)
    q = rng.uniform([-60, -40, -40, -90, 20, -90], [60, 40, 30, 90, 100, 90], (25, 6))
    rough = np.linalg.norm(_flange(q) - ANCHOR_MM, axis=1)
    return PoseData(q, rough - 50.0, _flange(q) + rng.normal(0, 0.01, (25, 3)),
                    approach=families.approach_signs(q, "row order"))


def _flange(q_deg: np.ndarray) -> np.ndarray:
    from station.model.kinematics import forward_position_mm

    return forward_position_mm(np.radians(q_deg), Geometry.nominal(ROBOT))


def _values(terms: TermSet, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    values = np.zeros(N_PARAMETERS + terms.n_parameters)
    values[:24] = rng.normal(0.0, 1e-3, 24)
    values[ANCHOR], values[HOOK], values[CABLE_ZERO] = ANCHOR_MM, HOOK_MM, -50.0
    values[N_PARAMETERS:] = terms.prior_sigma(ROBOT) * rng.normal(0.0, 1.0, terms.n_parameters)
    return values


def _numeric_jacobian(model: CableModel, values: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    out = np.empty((model.n_poses, values.size))
    for k in range(values.size):
        h = sigma[k] * 1e-4
        up, down = values.copy(), values.copy()
        up[k] += h
        down[k] -= h
        out[:, k] = (model.predict(up) - model.predict(down)) / (2 * h)
    return out


@pytest.mark.parametrize("kind", ["joints", "cartesian"])
@pytest.mark.parametrize("chosen", [("compliance",), ("backlash",), ("scale",), ("exit",),
                                    tuple(families.FAMILY_ORDER)])
def test_each_term_jacobian_matches_finite_differences(poses, kind, chosen):
    terms = TermSet(chosen, LOADS, tuple(ANCHOR_MM), tuple(HOOK_MM), "row order")
    model = TermModel(LAYOUT, poses, kind, terms)
    values = _values(terms, 1)
    predicted, jac = model.predict_and_jacobian(values)
    np.testing.assert_allclose(predicted, model.predict(values), atol=1e-9)
    sigma = np.r_[np.full(N_PARAMETERS, 1e-2), terms.prior_sigma(ROBOT)]
    numeric = _numeric_jacobian(model, values, sigma)
    scale = np.abs(numeric).max(axis=0) + 1e-12
    assert np.max(np.abs(jac - numeric) / scale) < 1e-5
    # every term column moves the lengths (none is zero on these poses)
    assert np.all(np.abs(jac[:, N_PARAMETERS:]).max(axis=0) > 0)


def test_one_pose_for_many_parameter_sets_matches_the_whole_prediction(poses):
    terms = TermSet(tuple(families.FAMILY_ORDER), LOADS, tuple(ANCHOR_MM), tuple(HOOK_MM))
    model = TermModel(LAYOUT, poses, "cartesian", terms)
    sets = np.stack([_values(terms, seed) for seed in range(4)])
    for pose in (0, 7):
        expected = [model.predict(v)[pose] for v in sets]
        np.testing.assert_allclose(model.predict_batch(sets, pose), expected, atol=1e-9)
    np.testing.assert_allclose(model.predict_many(sets)[2], model.predict(sets[2]), atol=1e-12)


def test_without_families_the_model_is_the_geometric_one(poses):
    assert type(cable_model(LAYOUT, poses, "joints", None)) is CableModel
    terms = TermSet(("compliance", "exit"), LOADS, tuple(ANCHOR_MM), tuple(HOOK_MM))
    values = _values(terms, 2)
    values[N_PARAMETERS:] = 0.0
    geometric = CableModel(LAYOUT, poses, "joints").predict(values[:N_PARAMETERS])
    np.testing.assert_allclose(TermModel(LAYOUT, poses, "joints", terms).predict(values),
                               geometric, atol=1e-9)


def test_gravity_torque_is_minus_the_gradient_of_the_potential_energy():
    loads = Loads(ROBOT.masses, 0.4, (10.0, 5.0, 40.0))
    geometry = Geometry.nominal(ROBOT)
    q = np.radians([[20.0, -30.0, 25.0, 40.0, 60.0, -30.0]])

    def potential_j(q_rad: np.ndarray) -> float:  # sum m g z, in N mm
        frames = link_transforms(q_rad, geometry)[0]
        z = [frames[i + 1, 2, 3] + frames[i + 1, 2, :3] @ ROBOT.masses.com_mm[i]
             for i in range(6)]
        z_payload = frames[6, 2, 3] + frames[6, 2, :3] @ np.array(loads.payload_com_mm)
        return GRAVITY_M_S2 * (float(ROBOT.masses.mass_kg @ z) + loads.payload_kg * z_payload)

    tau = joint_torques_nm(q, geometry, loads, HOOK_MM, ANCHOR_MM, np.array([500.0]))[0]
    for j in range(6):
        step = np.zeros((1, 6))
        step[0, j] = 1e-6
        gradient = (potential_j(q + step) - potential_j(q - step)) / 2e-6 / 1000.0  # N m
        assert tau[j] == pytest.approx(-gradient, abs=1e-6)
    assert tau[0] == pytest.approx(0.0, abs=1e-9)  # gravity has no moment about a vertical axis


def test_cable_torque_does_the_virtual_work_of_the_pull():
    loads = Loads(None, 0.0, (0.0, 0.0, 0.0), (2.0, 6.0), (100.0, 1000.0))
    geometry = Geometry.nominal(ROBOT)
    q = np.radians([[-15.0, 10.0, -20.0, 30.0, 45.0, 10.0]])
    length = np.array([650.0])
    tau = joint_torques_nm(q, geometry, loads, HOOK_MM, ANCHOR_MM, length)[0]

    def hook(q_rad: np.ndarray) -> np.ndarray:
        frame = link_transforms(q_rad, geometry)[0, 6]
        return frame[:3, 3] + frame[:3, :3] @ HOOK_MM

    towards = ANCHOR_MM - hook(q)
    force = loads.cable_force(length)[0] * towards / np.linalg.norm(towards)
    assert loads.cable_force(length)[0] == pytest.approx(2.0 + 4.0 * 550.0 / 900.0)
    for j in range(6):
        step = np.zeros((1, 6))
        step[0, j] = 1e-6
        work = force @ (hook(q + step) - hook(q - step)) / 2e-6 / 1000.0
        assert tau[j] == pytest.approx(work, abs=1e-7)


def test_approach_signs_follow_the_rows_or_are_fixed():
    q = np.array([[0, 0, 0, 0, 0, 0], [1, -1, 0, 2, 0, 0], [1, -2, 1, 1, 0, 0]], float)
    assert np.all(families.approach_signs(q, "fixed") == 1.0)
    signs = families.approach_signs(q, "row order")
    np.testing.assert_array_equal(signs[1], [1, -1, 1, 1, 1, 1])  # unmoved joints keep +1
    np.testing.assert_array_equal(signs[2], [1, -1, 1, -1, 1, 1])  # q1 kept its last sign
    with pytest.raises(ValueError):
        families.approach_signs(q, "sideways")


def test_parse_terms():
    assert families.parse_terms("auto") == "auto"
    assert families.parse_terms("none") == ()
    assert families.parse_terms("exit, compliance") == ("compliance", "exit")
    with pytest.raises(StationError, match="unknown term family 'gravity'"):
        families.parse_terms("compliance,gravity")


def test_term_set_round_trips_through_its_json():
    terms = TermSet(("compliance", "backlash", "exit"), LOADS, tuple(ANCHOR_MM), tuple(HOOK_MM),
                    "fixed")
    again = TermSet.from_json(terms.to_json(), ROBOT, "test")
    assert again.families == terms.families and again.approach == "fixed"
    assert again.loads.cable_force_n == LOADS.cable_force_n
    np.testing.assert_allclose(again.loads.masses.mass_kg, ROBOT.masses.mass_kg)
    assert again.names[:3] == ["compliance_q2", "compliance_q3", "compliance_q5"]
    with pytest.raises(StationError, match="terms are malformed"):
        TermSet.from_json({"families": ["exit"]}, ROBOT, "test")


def test_a_base_turning_steadily_accelerates_every_mass_centre_towards_its_axis():
    """Joint 1 (the vertical base axis) at omega rad/s, no acceleration: each centre of
    mass moves on a circle, a = omega^2 rho inwards (rho its distance from the axis);
    speeding up at alpha adds alpha rho along the circle."""
    from station.model.terms.statics import load_accelerations_m_s2, mass_centres_mm

    geometry = Geometry.nominal(ROBOT)
    q = np.radians([[20.0, -10.0, 15.0, 30.0, 40.0, 10.0]])
    omega, alpha = 1.2, 3.0
    centres = mass_centres_mm(link_transforms(q, geometry), LOADS)[0] * 1e-3  # m
    rho = centres[:, :2]
    steady = load_accelerations_m_s2(q, np.array([[omega, 0, 0, 0, 0, 0]]), np.zeros((1, 6)),
                                     geometry, LOADS)[0]
    np.testing.assert_allclose(steady[:, :2], -omega**2 * rho, atol=1e-5)
    np.testing.assert_allclose(steady[:, 2], 0.0, atol=1e-5)
    starting = load_accelerations_m_s2(q, np.zeros((1, 6)), np.array([[alpha, 0, 0, 0, 0, 0]]),
                                       geometry, LOADS)[0]
    tangent = np.column_stack([-rho[:, 1], rho[:, 0]])
    np.testing.assert_allclose(starting[:, :2], alpha * tangent, atol=1e-5)


def test_at_rest_the_inertia_adds_nothing_and_a_base_speeding_up_is_resisted():
    from station.model.terms.statics import load_accelerations_m_s2

    geometry = Geometry.nominal(ROBOT)
    q = np.radians([[20.0, -10.0, 15.0, 30.0, 40.0, 10.0]])
    length = np.array([600.0])
    static = joint_torques_nm(q, geometry, LOADS, HOOK_MM, ANCHOR_MM, length)
    still = load_accelerations_m_s2(q, np.zeros((1, 6)), np.zeros((1, 6)), geometry, LOADS)
    np.testing.assert_allclose(joint_torques_nm(q, geometry, LOADS, HOOK_MM, ANCHOR_MM, length,
                                                still), static, atol=1e-9)
    speeding = load_accelerations_m_s2(q, np.zeros((1, 6)), np.array([[3.0, 0, 0, 0, 0, 0]]),
                                       geometry, LOADS)
    moving = joint_torques_nm(q, geometry, LOADS, HOOK_MM, ANCHOR_MM, length, speeding)
    assert moving[0, 0] - static[0, 0] < 0  # d'Alembert: the inertia's torque opposes alpha
