"""The paper read exactly: which runs its theorem covers, what eq. u_bound bounds, and why a
counterexample inside the assumptions is possible at all."""

import math
from pathlib import Path

import numpy as np
import pytest

from loom_avoid_ros.core import PAPER_PARAMS, load_scenario, simulate
from loom_avoid_ros.core.law import u_ca
from loom_avoid_ros.core.metrics import theorem_assumptions
from loom_avoid_ros.core.regions import (enters_avoidance_set_outside_conflict_region,
                                         in_anti_target, in_avoidance_set, in_conflict_region)
from loom_avoid_ros.core.scenario import builtin_scenarios

SHIPPED = builtin_scenarios()
# pinned copies: the report rewrites config/counterexamples/
CX = Path(__file__).resolve().parents[1] / 'config' / 'known_limits'
P = PAPER_PARAMS


# Item: the shipped paper scenarios are outside the theorem (Assumptions 1 and 4) ------------

@pytest.mark.parametrize('name', ['paper_scenario_1', 'paper_scenario_2',
                                  'paper_scenario_1_noisy'])
def test_paper_scenarios_say_the_theorem_does_not_apply(name):
    summary = simulate(load_scenario(SHIPPED[name])).summary
    assert summary['theorem_applies'] is False
    reasons = summary['theorem_violations']
    assert any(r.startswith('Assumption 4 (a_o,max): obstacle acceleration reaches 1 m/s^2')
               for r in reasons), reasons
    assert any(r.startswith('Assumption 1: robot speed spans [0,') for r in reasons), reasons
    assert len(reasons) == 2, reasons
    text = Path(SHIPPED[name]).read_text()
    assert 'The theorem does NOT cover this scenario' in text  # and the scenario says so


@pytest.mark.parametrize('name', ['crossing_left', 'head_on_fast', 'parked_on_path',
                                  'pursuit_fast'])
def test_other_shipped_scenarios_are_inside_the_assumptions(name):
    summary = simulate(load_scenario(SHIPPED[name])).summary
    assert summary['theorem_applies'] is True and summary['theorem_violations'] == []


def test_the_assumption_check_flags_each_bound():
    sc = load_scenario(SHIPPED['crossing_left'])
    cols = dict(simulate(sc).columns)
    assert theorem_assumptions(sc.params, cols, sc.dt)['theorem_applies']
    fast = dict(cols, obstacle_speed=np.full_like(cols['obstacle_speed'], 2.5))
    turning = dict(cols, obstacle_heading=np.arange(len(cols['t'])) * 0.6 * sc.dt)
    slow = dict(cols, robot_v=np.full_like(cols['robot_v'], 0.1))
    for changed, text in ((fast, 'V_o,max'), (turning, 'psi_dot_o,max'), (slow, 'V_r,min')):
        out = theorem_assumptions(sc.params, changed, sc.dt)
        assert not out['theorem_applies'] and text in ' '.join(out['theorem_violations'])
    unproven = sc.params.replace(omega=1.7)
    out = theorem_assumptions(unproven, cols, sc.dt)
    assert any(r.startswith('Sufficient condition') for r in out['theorem_violations'])


# Item: eq. u_bound -- holds outside A for the paper's gains, fails for other valid gains ---

def term_by_term_bound(p):
    """sup of |u_ca| outside A, term by term: |x1| < 1/tau_safe (A1 with Delta_t >= 0),
    |x3| <= L and rho > r (outside T), the buffer r + (x6 + V_o,max) Delta_t >= r,
    |a_r| <= a_r,max, x6 >= V_r,min."""
    g2b = p.gamma ** 2 / p.beta
    x1 = 1.0 / p.tau_safe
    big_l = p.los_rate_bound
    alpha_1 = (p.k * x1 ** 2 + p.v_r_max * big_l + p.a_r_max) / p.r
    alpha_2 = 2.0 * p.beta * p.omega * x1 / (p.v_r_min + p.v_o_max)
    return g2b * (x1 ** 2 + alpha_1) + alpha_2 + big_l


def test_u_bound_as_printed_holds_outside_a_for_the_papers_gains():
    assert term_by_term_bound(P) == pytest.approx(175.84, abs=0.01)
    assert P.u_max_bound() == pytest.approx(831.65, abs=0.01)
    # and the law itself, on random consistent geometries outside A, stays below both
    rng = np.random.default_rng(7)
    n = 200000
    rho = rng.uniform(P.r, 3.0, n)
    los = rng.uniform(-math.pi, math.pi, n)
    heading = rng.uniform(-math.pi, math.pi, n)
    speed = rng.uniform(P.v_r_min, P.v_r_max, n)
    o_speed = rng.uniform(0.0, P.v_o_max, n)
    o_heading = rng.uniform(-math.pi, math.pi, n)
    accel = rng.uniform(-P.a_r_max, P.a_r_max, n)
    # eqs. dynamic_LOS and lambdadot from the relative motion
    rho_dot = o_speed * np.cos(o_heading - los) - speed * np.cos(heading - los)
    los_rate = (o_speed * np.sin(o_heading - los) - speed * np.sin(heading - los)) / rho
    loom = np.minimum(rho_dot / rho, 0.0)
    outside = ~in_avoidance_set(P, rho=rho, loom=loom, heading=heading, los=los, speed=speed)
    assert np.count_nonzero(outside) > n // 4
    u = np.abs(u_ca(P, loom=loom, los=los, los_rate=los_rate, heading=heading, speed=speed,
                    accel=accel))[outside]
    assert u.max() <= term_by_term_bound(P) <= P.u_max_bound()


def test_u_bound_as_printed_fails_for_other_gains_that_pass_every_condition():
    p = P.replace(omega=100.0)
    assert p.violations() == []                                # all four conditions hold
    assert p.u_max_bound() == pytest.approx(831.65, abs=0.01)  # eq. u_bound has no omega
    # fleeing straight away at V_r,min from a 2 m/s pursuer, 0.95 m behind
    rho, speed, o_speed = 0.95, 0.2, 2.0
    loom = (speed - o_speed) / rho                             # -1.895 1/s
    state = dict(rho=rho, loom=loom, heading=math.pi, los=0.0, speed=speed)
    assert not in_avoidance_set(p, **state)                   # outside A (Delta_t = 0)
    assert not in_anti_target(p, rho=rho, loom=loom)
    assert in_conflict_region(p, **state)                     # in Omega_A, where the proof works
    value = u_ca(p, loom=loom, los=0.0, los_rate=0.0, heading=math.pi, speed=speed, accel=0.0)
    assert value == pytest.approx(1152.8, abs=0.05)
    assert value > p.u_max_bound()
    assert term_by_term_bound(p) >= value                      # the honest bound does hold


# Item: the strict xfail 'law as printed escapes a slower pursuer' breaks no assumption -----

def test_the_slower_pursuer_counterexample_breaks_no_assumption_and_enters_a_outside_omega():
    sc = load_scenario(CX / 'cx_paper_pursuit_s312880956.yaml')
    result = simulate(sc)
    c, p = result.columns, sc.params
    # every stated assumption and sufficient condition holds over the whole run
    assert result.summary['theorem_applies'], result.summary['theorem_violations']
    assert p.violations() == []
    assert c['obstacle_speed'].max() < c['robot_v'].max()      # slower than V_r,max ...
    assert c['obstacle_speed'].min() > p.v_r_min               # ... faster than V_r,min
    # yet T is entered -- through a part of A's boundary the printed Omega_A does not touch
    assert result.summary['entered_anti_target']
    los = np.arctan2(c['obstacle_y'] - c['robot_y'], c['obstacle_x'] - c['robot_x'])
    loom = np.minimum(c['rho_dot'] / c['rho'], 0.0)
    kw = dict(rho=c['rho'], loom=loom, heading=c['robot_yaw'], los=los, speed=c['robot_v'])
    inside_a = in_avoidance_set(p, **kw)
    first = int(np.argmax(inside_a))
    assert 15.0 < c['t'][first] < 15.6 and not inside_a[:first].any()
    assert not in_conflict_region(p, **kw).any()               # never in Omega_A at all
    assert enters_avoidance_set_outside_conflict_region(p, **kw)[first]
    # it enters A closing slowly (TTC ~ 6 s), the loom far above Omega_A's -beta/gamma
    assert -0.2 < loom[first] < -0.1 and -p.beta / p.gamma < -1.0
    # fleeing straight away (|psi - lambda| ~ pi) at V_r,min: the law has no authority left
    rel = np.abs(np.remainder(c['robot_yaw'][first] - los[first] + math.pi, 2 * math.pi)
                 - math.pi)
    assert rel > math.pi - 0.05 and c['robot_v'][first] == pytest.approx(p.v_r_min)
