r"""Tire models: mu as a function of the slip of Eq. (4) of [1]_.

Each model is a frozen dataclass with a `mu` method, odd in slip, so that
braking (s < 0) gives mu < 0. ``stiffness`` is the initial slope
:math:`d\mu/ds` at zero slip wherever a model has one.

References
----------
.. [1] S. Mueller, M. Uchanski, K. Hedrick, ASME JDSMC 125 (2003) 607.
.. [2] H. B. Pacejka, "Tire and Vehicle Dynamics", 3rd ed., 2012.
.. [3] M. Burckhardt, "Fahrwerktechnik: Radschlupf-Regelsysteme", 1993.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from tirefriction_ros.core.regression import fit_slip_slope
from tirefriction_ros.sim.errors import ScenarioError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray


class TireModel(Protocol):
    """What the vehicle needs of a tire: mu of slip, and the peak mu."""

    @property
    def mu_max(self) -> float:
        """Peak friction coefficient."""
        ...

    def mu(self, s: ArrayLike) -> NDArray[np.float64]:
        """Friction coefficient at slip ``s``."""
        ...


@runtime_checkable
class SlopedTireModel(TireModel, Protocol):
    """A tire that also gives mu and its slope at one slip in scalar arithmetic.

    The simulator's integrator uses `mu_slope` when a tire has it: one call
    with plain floats instead of two array evaluations of `mu` for a
    finite-difference slope.
    """

    def mu_slope(self, s: float) -> tuple[float, float]:
        r"""Friction coefficient and :math:`d\mu/ds` at slip ``s``."""
        ...


def brush_slip(s: ArrayLike) -> NDArray[np.float64]:
    r"""Brush-model slip :math:`s_1 = (r\omega - v)/(r\omega)` from the slip of Eq. (4).

    Braking: :math:`s_1 = s/(1+s)`, unbounded as the wheel locks; traction:
    :math:`s_1 = s`.
    """
    x = np.asarray(s, dtype=np.float64)
    with np.errstate(divide='ignore'):
        return np.where(x < 0, x / np.maximum(1.0 + x, 1e-12), x)


def brush_mu(s1: ArrayLike, theta: float, mu0: float) -> NDArray[np.float64]:
    r"""Brush model with parabolic pressure, Eq. (8) of [1]_.

    Parameters
    ----------
    s1 : array_like
        Brush slip :math:`(r\omega - v)/(r\omega)`.
    theta : float
        :math:`\theta = 4a^2bk_b/(3N_z)`; the initial slope is :math:`3\theta`.
    mu0 : float
        Friction coefficient of the road, the model's mu_max.

    Returns
    -------
    mu : ndarray
        Friction coefficient.

    Notes
    -----
    .. math::
        \mu(s_1) = 3\theta s_1 - \frac{3\theta^2}{\mu_0} s_1|s_1|
                   + \frac{\theta^3}{\mu_0^2} s_1^3
        \quad\text{for } |s_1| < \mu_0/\theta,
        \qquad \mu_0\,\mathrm{sign}(s_1) \text{ beyond.}

    The linear term does not depend on the road; the others do: the secant
    effect of Sec. 3.1.

    Examples
    --------
    >>> from tirefriction_ros.sim.tires import brush_mu
    >>> float(brush_mu(-0.5, 10.0, 0.8)), float(brush_mu(0.08, 10.0, 0.8))
    (-0.8, 0.8)
    """
    x = np.asarray(s1, dtype=np.float64)
    a = np.abs(x)
    inner = 3 * theta * x - 3 * theta**2 * x * a / mu0 + theta**3 * x**3 / mu0**2
    return np.where(a < mu0 / theta, inner, mu0 * np.sign(x))


@dataclass(frozen=True)
class BrushTire:
    r"""Brush model of Eq. (8); ``stiffness`` is :math:`3\theta`."""

    mu_max: float = 1.0
    stiffness: float = 30.0

    def __post_init__(self) -> None:
        _positive(mu_max=self.mu_max, stiffness=self.stiffness)

    def mu(self, s: ArrayLike) -> NDArray[np.float64]:
        """Friction coefficient at slip ``s``."""
        return brush_mu(brush_slip(s), self.stiffness / 3.0, self.mu_max)

    def mu_slope(self, s: float) -> tuple[float, float]:
        r"""Friction coefficient and its slope :math:`d\mu/ds` at one slip.

        Notes
        -----
        With :math:`s_1 = s/(1+s)` when braking, :math:`ds_1/ds = 1/(1+s)^2`,
        and inside the adhesion range Eq. (8) differentiates to
        :math:`d\mu/ds_1 = 3\theta(1 - \theta|s_1|/\mu_0)^2`; beyond it the
        slope is 0. Equal to `mu` to rounding (tested).
        """
        theta, mu0 = self.stiffness / 3.0, self.mu_max
        if s < 0:
            one = max(1.0 + s, 1e-12)
            s1, ds1 = s / one, 1.0 / (one * one)
        else:
            s1, ds1 = s, 1.0
        a = abs(s1)
        if a >= mu0 / theta:
            return math.copysign(mu0, s1), 0.0
        inner = 3 * theta * s1 - 3 * theta**2 * s1 * a / mu0 + theta**3 * s1**3 / mu0**2
        # d mu / d s1 = 3 theta (1 - theta |s1| / mu0)^2
        rest = 1.0 - theta * a / mu0
        return inner, 3 * theta * rest * rest * ds1


@dataclass(frozen=True)
class MagicFormulaTire:
    r"""Pacejka's Magic Formula [2]_ with peak D = mu_max and BCD = stiffness.

    .. math:: \mu = D\sin(C\arctan(Bs - E(Bs - \arctan Bs)))
    """

    mu_max: float = 1.0
    stiffness: float = 30.0
    shape: float = 1.65
    curvature: float = 0.3

    def __post_init__(self) -> None:
        _positive(mu_max=self.mu_max, stiffness=self.stiffness, shape=self.shape)
        if self.curvature >= 1.0:
            msg = f'curvature E must be below 1, got {self.curvature!r}'
            raise ScenarioError(msg)

    def mu(self, s: ArrayLike) -> NDArray[np.float64]:
        """Friction coefficient at slip ``s``."""
        x = np.asarray(s, dtype=np.float64)
        b = self.stiffness / (self.shape * self.mu_max)
        bx = b * x
        return self.mu_max * np.sin(
            self.shape * np.arctan(bx - self.curvature * (bx - np.arctan(bx)))
        )

    def mu_slope(self, s: float) -> tuple[float, float]:
        r"""Friction coefficient and its slope :math:`d\mu/ds` at one slip.

        Notes
        -----
        With :math:`\phi = Bs - E(Bs - \arctan Bs)`,
        :math:`d\mu/ds = DC\cos(C\arctan\phi)\,\phi'/(1+\phi^2)` and
        :math:`\phi' = B - EB(1 - 1/(1 + B^2s^2))`.
        """
        b = self.stiffness / (self.shape * self.mu_max)
        bx = b * s
        e = self.curvature
        phi = bx - e * (bx - math.atan(bx))
        dphi = b - e * b * (1.0 - 1.0 / (1.0 + bx * bx))
        angle = self.shape * math.atan(phi)
        return (self.mu_max * math.sin(angle),
                self.mu_max * self.shape * math.cos(angle) * dphi / (1.0 + phi * phi))


@dataclass(frozen=True)
class BurckhardtTire:
    r"""Burckhardt's model [3]_: :math:`\mu = c_1(1 - e^{-c_2|s|}) - c_3|s|`, odd in s.

    The defaults are Burckhardt's dry asphalt (1.2801, 23.99, 0.52).
    """

    c1: float = 1.2801
    c2: float = 23.99
    c3: float = 0.52

    def __post_init__(self) -> None:
        _positive(c1=self.c1, c2=self.c2)

    @property
    def mu_max(self) -> float:
        r"""Peak of the curve, at :math:`|s| = \ln(c_1c_2/c_3)/c_2`."""
        if self.c3 <= 0:
            return self.c1
        peak = np.log(self.c1 * self.c2 / self.c3) / self.c2
        return float(self.c1 * (1 - np.exp(-self.c2 * peak)) - self.c3 * peak)

    @property
    def stiffness(self) -> float:
        """Initial slope :math:`c_1c_2 - c_3`."""
        return self.c1 * self.c2 - self.c3

    def mu(self, s: ArrayLike) -> NDArray[np.float64]:
        """Friction coefficient at slip ``s``."""
        x = np.asarray(s, dtype=np.float64)
        a = np.abs(x)
        return np.sign(x) * (self.c1 * (1 - np.exp(-self.c2 * a)) - self.c3 * a)

    def mu_slope(self, s: float) -> tuple[float, float]:
        r"""Friction coefficient and its slope :math:`c_1c_2e^{-c_2|s|} - c_3` at one slip."""
        a = abs(s)
        decay = math.exp(-self.c2 * a)
        mu = self.c1 * (1 - decay) - self.c3 * a
        sign = 0.0 if s == 0 else math.copysign(1.0, s)
        return sign * mu, self.c1 * self.c2 * decay - self.c3


def _positive(**values: float) -> None:
    for name, value in values.items():
        if not value > 0:
            msg = f'tire parameter {name} must be positive, got {value!r}'
            raise ScenarioError(msg)


def make_tire(model: str, mu_max: float, stiffness: float) -> TireModel:
    """Build a tire model by name with a given peak and initial slope.

    Parameters
    ----------
    model : {'brush', 'magic_formula', 'burckhardt'}
        Model name.
    mu_max : float
        Peak friction coefficient.
    stiffness : float
        Initial slope d mu / d s.

    Raises
    ------
    ScenarioError
        For an unknown model.
    """
    if model == 'brush':
        return BrushTire(mu_max, stiffness)
    if model == 'magic_formula':
        return MagicFormulaTire(mu_max, stiffness)
    if model == 'burckhardt':
        # dry asphalt's shape, scaled in mu to the peak and in slip to the slope:
        # c1' = c1 m, c3' = c3 m c2'/c2, and the slope c1' c2' - c3' = stiffness
        base = BurckhardtTire()
        scale = mu_max / base.mu_max
        c2 = stiffness / (scale * (base.c1 - base.c3 / base.c2))
        return BurckhardtTire(base.c1 * scale, c2, base.c3 * scale * c2 / base.c2)
    msg = f"tire model must be 'brush', 'magic_formula' or 'burckhardt', got {model!r}"
    raise ScenarioError(msg)


def secant_slope(tire: TireModel, mu_cut: float, n: int = 2001) -> float:
    r"""Slope k of s = mu/k + delta fitted to a tire's curve up to demand ``mu_cut``.

    The curve is sampled evenly in mu from 0 to ``-mu_cut`` (braking), as a
    crescendo braking with a linear force ramp would sample it, and fitted by
    `~tirefriction_ros.core.regression.fit_slip_slope` (Eq. 6-7 of [1]_). For
    a curve that bends over, the result lies between the tangent slope at 0
    and the secant to ``mu_cut``: the secant effect of Sec. 3.1.

    Raises
    ------
    ValueError
        If ``mu_cut`` is not below the tire's mu_max.

    Examples
    --------
    >>> from tirefriction_ros.sim.tires import BrushTire, secant_slope
    >>> k_dry = secant_slope(BrushTire(1.0, 28.0), 0.4)
    >>> k_wet = secant_slope(BrushTire(0.6, 28.0), 0.4)
    >>> k_wet < k_dry < 28.0
    True
    """
    if not 0 < mu_cut < tire.mu_max:
        msg = f'mu_cut must lie in (0, mu_max={tire.mu_max!r}), got {mu_cut!r}'
        raise ValueError(msg)
    s = -np.linspace(0.0, 1.0, 200_001) ** 2  # dense near 0, where the curve is steep
    mu = tire.mu(s)
    rising = np.flatnonzero(np.diff(mu) >= 0)
    stop = rising[0] + 1 if rising.size else s.size
    grid = -np.linspace(0.0, mu_cut, n)
    s_at = np.interp(-grid, -mu[:stop], -s[:stop]) * -1.0
    return fit_slip_slope(grid, s_at).k
