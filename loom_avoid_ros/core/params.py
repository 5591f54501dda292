"""Parameters of the avoidance law and the sufficient conditions of the paper's theorem.

Symbols follow the paper (Marinho et al., "Biologically Inspired Collision Avoidance Without
Distance Information"): Assumptions 1-4, eqs. ``omega``, ``kgain``, ``track_bound``,
``accel_bound`` and ``u_bound``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from .errors import ParameterError

__all__ = ['AvoidanceParams', 'Condition', 'PAPER_PARAMS']


def _spec(default: float, unit: str, description: str, *, low: float, high: float,
          low_inclusive: bool = False) -> Any:
    return field(default=default, metadata={
        'unit': unit, 'description': description,
        'low': low, 'high': high, 'low_inclusive': low_inclusive})


@dataclass(frozen=True)
class Condition:
    """One sufficient condition of the theorem, evaluated for a parameter set.

    Attributes:
        name: Equation label in the paper (``omega``, ``kgain``, ``track_bound``,
            ``accel_bound``).
        text: The inequality in words, with symbols.
        value: Left-hand side (the parameter being constrained).
        bound: Right-hand side.
        relation: ``'>'``, ``'>='``, ``'<'`` or ``'<='`` (value relation bound must hold).
        holds: Whether the inequality holds.
        margin: Signed distance to the bound, positive when the condition holds.
    """

    name: str
    text: str
    value: float
    bound: float
    relation: str
    holds: bool
    margin: float

    def describe(self) -> str:
        """One human-readable line: condition, numbers and margin."""
        verdict = 'holds' if self.holds else 'VIOLATED'
        return (f'eq. {self.name}: {self.text}: {self.value:.6g} {self.relation} '
                f'{self.bound:.6g} {verdict} (margin {self.margin:+.4g})')


def _compare(value: float, relation: str, bound: float) -> tuple[bool, float]:
    if relation in ('>', '>='):
        margin = value - bound
        holds = margin > 0.0 if relation == '>' else margin >= 0.0
    else:
        margin = bound - value
        holds = margin > 0.0 if relation == '<' else margin >= 0.0
    return holds, margin


@dataclass(frozen=True)
class AvoidanceParams:
    """Design parameters and assumed bounds of the avoidance law (SI units).

    Defaults are the paper's experiment (Section VI). The paper does not state the obstacle's
    acceleration bound a_o_max; with k = 1 eq. ``kgain`` admits only a_o_max <= 0.0027 m/s^2,
    so the default is 0 (an obstacle moving at constant speed).

    Raises:
        ParameterError: A value is not finite or not physical (the message names the field).
    """

    r: float = _spec(0.5, 'm', 'safety distance r', low=0.0, high=100.0)
    tau_safe: float = _spec(0.5, 's', 'minimum time-to-collision tau_safe', low=0.0, high=100.0)
    beta: float = _spec(6.3, 'rad/s', 'avoidance-set design parameter beta', low=0.0,
                        high=1000.0)
    omega: float = _spec(1.75, 'm', 'conflict-region outer range omega (eq. omega)', low=0.0,
                         high=1000.0)
    k: float = _spec(1.0, '1', 'loom gain k (eq. kgain)', low=0.0, high=1e6)
    v_r_min: float = _spec(0.2, 'm/s', 'robot minimum speed V_r,min', low=0.0, high=100.0)
    v_r_max: float = _spec(0.5, 'm/s', 'robot maximum speed V_r,max', low=0.0, high=100.0)
    v_o_max: float = _spec(2.0, 'm/s', 'obstacle maximum speed V_o,max', low=0.0, high=100.0)
    psi_dot_o_max: float = _spec(0.5, 'rad/s', 'obstacle maximum turn rate', low=0.0,
                                 high=100.0)
    a_r_max: float = _spec(3.5, 'm/s^2', 'robot maximum acceleration a_r,max', low=0.0,
                           high=1000.0)
    a_o_max: float = _spec(0.0, 'm/s^2', 'obstacle maximum acceleration a_o,max', low=0.0,
                           high=1000.0, low_inclusive=True)
    u_tr_max: float = _spec(1.0, 'rad/s', 'tracking turn-rate authority u_tr,max', low=0.0,
                            high=1000.0)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f.name, f'expected a number, got {value!r}')
            if not math.isfinite(value):
                raise ParameterError(f.name, f'must be finite, got {value!r}')
            low, high = f.metadata['low'], f.metadata['high']
            too_low = value < low if f.metadata['low_inclusive'] else value <= low
            if too_low or value > high:
                lo = '[' if f.metadata['low_inclusive'] else '('
                raise ParameterError(
                    f.name, f'{value!r} {f.metadata["unit"]} is outside {lo}{low:g}, {high:g}]')
            object.__setattr__(self, f.name, float(value))
        if self.v_r_min >= self.v_r_max:
            raise ParameterError(
                'v_r_min', f'must be below v_r_max ({self.v_r_min:g} >= {self.v_r_max:g} m/s)')

    # Derived quantities --------------------------------------------------------------------

    @property
    def gamma(self) -> float:
        """Gamma = tau_safe * beta + pi (definition below eq. ``omega``)."""
        return self.tau_safe * self.beta + math.pi

    @property
    def los_rate_bound(self) -> float:
        """L = (V_r,max + V_o,max) / r: bound on |lambda-dot| outside the anti-target set."""
        return (self.v_r_max + self.v_o_max) / self.r

    def conditions(self) -> tuple[Condition, ...]:
        """The theorem's four sufficient conditions, evaluated for these parameters."""
        g, b = self.gamma, self.beta
        omega_bound = self.r + (self.v_r_max + self.v_o_max) * math.pi / b
        k_bound = (g / b) ** 2 * (self.v_o_max * self.psi_dot_o_max + self.a_o_max)
        track = min(b * b * self.omega / (self.v_r_max * g), b)
        accel = b * b * self.omega / (g * math.pi)
        rows = (
            ('omega', 'omega > r + (V_r,max + V_o,max) pi / beta', self.omega, '>',
             omega_bound),
            ('kgain', 'k >= (gamma/beta)^2 (V_o,max psi_dot_o,max + a_o,max)', self.k, '>=',
             k_bound),
            ('track_bound', 'u_tr,max < min(beta^2 omega / (V_r,max gamma), beta)',
             self.u_tr_max, '<', track),
            ('accel_bound', 'a_r,max < beta^2 omega / (gamma pi)', self.a_r_max, '<', accel),
        )
        out = []
        for name, text, value, relation, bound in rows:
            holds, margin = _compare(value, relation, bound)
            out.append(Condition(name, text, value, bound, relation, holds, margin))
        return tuple(out)

    def violations(self) -> list[str]:
        """One human-readable string per violated sufficient condition; empty when all hold."""
        return [c.describe() for c in self.conditions() if not c.holds]

    def u_max_bound(self) -> float:
        """Eq. ``u_bound`` as printed [rad/s].

        The paper's tau_r is undefined; it is read as tau_safe. As printed, the bound drops the
        x1^2 and a_r terms of alpha_1, so it is not a term-by-term bound of eq. ``ca_control``:
        measure the real peak of |u_ca| instead of trusting it.
        """
        g, b, tau = self.gamma, self.beta, self.tau_safe
        big_l = self.los_rate_bound
        inner = (self.k * (1.0 / tau) ** 2
                 + self.v_r_max * big_l / (self.r + (self.v_r_min + self.v_o_max) * math.pi / b))
        return g * g / b * inner + 2.0 * g * g / (self.v_r_min * tau) + big_l

    # Construction helpers -----------------------------------------------------------------

    def replace(self, **changes: float) -> AvoidanceParams:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def field_specs(cls) -> dict[str, Mapping[str, Any]]:
        """Per field: default, unit, description and the allowed range (for ROS descriptors)."""
        return {f.name: {'default': f.default, **f.metadata} for f in dataclasses.fields(cls)}

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], source: str = '<mapping>') -> AvoidanceParams:
        """Build from a mapping of field names; unknown keys are an error.

        Raises:
            ParameterError: An unknown key or a bad value; the message names ``source``.
        """
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ParameterError(unknown[0], f'unknown avoidance parameter in {source} '
                                             f'(known: {", ".join(sorted(names))})')
        try:
            return cls(**dict(values))
        except ParameterError as exc:
            raise ParameterError(exc.field, f'{exc.reason} (in {source})') from None

    def as_dict(self) -> dict[str, float]:
        """The fields as a plain dict (for YAML, JSON and ROS parameters)."""
        return dataclasses.asdict(self)


PAPER_PARAMS = AvoidanceParams()
"""The paper's experiment parameters (beta = 6.3, omega = 1.75, k = 1, r = 0.5 m, ...)."""
