"""The paper's regions against their printed definitions (Section V), state by state."""

import math

import numpy as np
import pytest

from loom_avoid_ros.core import PAPER_PARAMS
from loom_avoid_ros.core.regions import (enters_avoidance_set_outside_conflict_region,
                                         in_anti_target, in_avoidance_set, in_conflict_box,
                                         in_conflict_region)

P = PAPER_PARAMS
GAMMA = P.tau_safe * P.beta + math.pi   # gamma = tau_safe beta + pi = 6.2916


def random_states(n=20000, seed=3):
    rng = np.random.default_rng(seed)
    return {'rho': rng.uniform(0.3, 2.5, n), 'loom': np.minimum(rng.uniform(-3.0, 0.5, n), 0.0),
            'heading': rng.uniform(-math.pi, math.pi, n), 'los': rng.uniform(-math.pi, math.pi, n),
            'speed': rng.uniform(P.v_r_min, P.v_r_max, n)}


def printed_omega(rho, loom, heading, los, speed):
    """Omega_A for one state, written out from the paper's inequalities."""
    rel = abs(math.remainder(heading - los, 2.0 * math.pi))    # |x5 - x2| in [0, pi]
    delta_t = (math.pi - rel) / P.beta
    x1, inv_x4 = loom, rho
    return (-1.0 / (P.tau_safe + delta_t) < x1 <= -P.beta / GAMMA
            and P.r + (speed + P.v_o_max) * delta_t < inv_x4 <= P.omega)


def printed_a(rho, loom, heading, los, speed):
    rel = abs(math.remainder(heading - los, 2.0 * math.pi))
    delta_t = (math.pi - rel) / P.beta
    return (loom <= -1.0 / (P.tau_safe + delta_t)
            or rho <= P.r + (speed + P.v_o_max) * delta_t)


def test_conflict_region_is_the_printed_set_state_by_state():
    s = random_states()
    omega = in_conflict_region(P, **s)
    want = np.array([printed_omega(*row) for row in zip(*(s[k] for k in
                                                            ('rho', 'loom', 'heading', 'los',
                                                             'speed')))])
    np.testing.assert_array_equal(omega, want)
    assert 500 < np.count_nonzero(omega) < len(omega) // 2  # the sample does exercise both


def test_avoidance_set_is_the_printed_set_and_contains_t():
    s = random_states()
    inside = in_avoidance_set(P, **s)
    want = np.array([printed_a(*row) for row in zip(*(s[k] for k in
                                                        ('rho', 'loom', 'heading', 'los',
                                                         'speed')))])
    np.testing.assert_array_equal(inside, want)
    assert np.all(inside[in_anti_target(P, rho=s['rho'], loom=s['loom'])])  # T within A


def test_printed_conflict_region_is_delta_a_minus_a_for_delta_a_a_union_the_box():
    s = random_states()
    a = in_avoidance_set(P, **s)
    box = in_conflict_box(P, rho=s['rho'], loom=s['loom'])
    omega = in_conflict_region(P, **s)
    np.testing.assert_array_equal(omega, (a | box) & ~a)   # Omega_A = Delta_A minus A
    assert not np.any(omega & a)                          # disjoint from A, as it must be


def test_printed_conflict_region_is_empty_head_on():
    # |x5 - x2| = 0: -1/(tau_safe + pi/beta) = -beta/gamma, the loom interval is empty
    s = random_states()
    s['heading'] = s['los'].copy()
    assert -1.0 / (P.tau_safe + math.pi / P.beta) == pytest.approx(-P.beta / GAMMA)
    assert not np.any(in_conflict_region(P, **s))


def test_a_points_worked_by_hand():
    side = {'heading': math.pi / 2, 'los': 0.0, 'speed': 0.4}   # Delta_t = (pi/2)/beta
    delta_t = (math.pi / 2) / P.beta
    assert P.r + (0.4 + P.v_o_max) * delta_t == pytest.approx(1.0984, abs=1e-4)
    assert -1.0 / (P.tau_safe + delta_t) == pytest.approx(-1.3346, abs=1e-4)
    assert in_conflict_region(P, rho=1.5, loom=-1.1, **side)            # inside both bands
    assert not in_conflict_region(P, rho=1.5, loom=-0.9, **side)        # approach too slow
    assert not in_conflict_region(P, rho=1.8, loom=-1.1, **side)        # beyond omega
    assert not in_conflict_region(P, rho=1.05, loom=-1.1, **side)       # inside A2
    assert in_avoidance_set(P, rho=1.05, loom=-1.1, **side)
    assert not in_conflict_region(P, rho=1.5, loom=-1.4, **side)        # inside A1
    assert in_avoidance_set(P, rho=1.5, loom=-1.4, **side)


def test_printed_conflict_region_does_not_enclose_a():
    # Fleeing (|x5 - x2| = pi, Delta_t = 0), closing slowly: A2 = {rho <= r}. Just outside A
    # the state is not in Omega_A either (x1 > -beta/gamma), so a trajectory can cross into A
    # without passing through the region where the proof's inequalities hold.
    flee = {'heading': math.pi, 'los': 0.0, 'speed': 0.2}
    outside, inside = dict(rho=0.51, loom=-0.16, **flee), dict(rho=0.49, loom=-0.16, **flee)
    assert not in_avoidance_set(P, **outside) and not in_conflict_region(P, **outside)
    assert in_avoidance_set(P, **inside)
    track = {k: np.array([outside[k], inside[k]]) for k in outside}
    np.testing.assert_array_equal(enters_avoidance_set_outside_conflict_region(P, **track),
                                  [False, True])
    # entering from inside Omega_A is not flagged
    side = {'heading': np.full(2, math.pi / 2), 'los': np.zeros(2), 'speed': np.full(2, 0.4)}
    through = enters_avoidance_set_outside_conflict_region(
        P, rho=np.array([1.5, 1.05]), loom=np.array([-1.1, -1.1]), **side)
    np.testing.assert_array_equal(through, [False, False])
