"""The estimator's parameter groups, and `EstimatorConfig`, which holds them all.

Each group is one validated frozen dataclass of `tirefriction_ros.core.schema`;
its dotted names (``classifier.mu_cut``) are the ROS parameter names.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

from tirefriction_ros.core.errors import ConfigError
from tirefriction_ros.core.schema import ParamGroup, param

if TYPE_CHECKING:
    from collections.abc import Mapping

GRAVITY_MPS2 = 9.80665
DEFAULT_WHEEL_NAMES = ('wheel_fl', 'wheel_fr', 'wheel_rl', 'wheel_rr')
#: The decision rules of ``classifier.method``.
CLASSIFIER_METHODS = ('paper', 'likelihood', 'shape')
#: The values of ``vehicle.driven_axle``: ``none`` is a car in neutral (the paper's test).
DRIVEN_AXLES = ('none', 'front', 'rear', 'all')
#: Columns (in FL, FR, RL, RR order) of the wheels each ``vehicle.driven_axle`` drives.
DRIVEN_COLUMNS: dict[str, tuple[int, ...]] = {
    'none': (), 'front': (0, 1), 'rear': (2, 3), 'all': (0, 1, 2, 3),
}


@dataclass(frozen=True)
class VehicleParams(ParamGroup):
    """Vehicle parameters of the force observer (Eq. 10-11) and load model (Eq. 9)."""

    prefix: ClassVar[str] = 'vehicle'

    mass_kg: float = param(1500.0, 'Vehicle mass m including wheels, kg.', low=100.0, high=60000.0)
    wheel_radius_m: float = param(0.31, 'Nominal rolling radius r, m.', low=0.1, high=1.5)
    wheel_inertia_kgm2: float = param(1.2, 'Wheel spin inertia J, kg m^2.', low=0.01, high=100.0)
    wheel_mass_kg: float = param(20.0, 'Unsprung mass m_wh of one wheel, kg.', low=1.0, high=500.0)
    cg_to_front_m: float = param(1.15, 'Distance l_f from CG to front axle, m.', low=0.2, high=5.0)
    cg_to_rear_m: float = param(1.55, 'Distance l_r from CG to rear axle, m.', low=0.2, high=5.0)
    cg_height_m: float = param(0.55, 'CG height above ground, m.', low=0.1, high=3.0)
    pitch_inertia_kgm2: float = param(
        2400.0, 'Sprung-mass pitch inertia, kg m^2.', low=10.0, high=1e6
    )
    front_spring_npm: float = param(
        32000.0, 'Suspension spring c at one front corner, N/m.', low=1e3, high=1e7
    )
    rear_spring_npm: float = param(
        30000.0, 'Suspension spring c at one rear corner, N/m.', low=1e3, high=1e7
    )
    front_damper_nspm: float = param(
        3200.0, 'Suspension damper d at one front corner, N s/m.', low=10.0, high=1e6
    )
    rear_damper_nspm: float = param(
        3000.0, 'Suspension damper d at one rear corner, N s/m.', low=10.0, high=1e6
    )
    drag_coefficient_kgpm: float = param(
        0.40, 'Aerodynamic drag c_d in F_d = c_d v^2, kg/m.', low=0.0, high=20.0
    )
    rolling_resistance: float = param(
        0.012, 'Rolling resistance coefficient f_r in F_r = f_r m g.', low=0.0, high=0.1
    )
    brake_front_share: float = param(
        0.7, 'Front axle share of the brake force at steady deceleration; splits the total '
        'force of Eq. 10 between the braked wheels when /vehicle/brake_torque is not '
        'published (with it, the force of each wheel comes from its own torque).',
        low=0.0, high=1.0,
    )
    driven_axle: str = param(
        'none', "Axle the engine drives: 'front', 'rear' or 'all' enables traction events "
        "(the driven wheels' slip during acceleration); 'none', a car in neutral as in the "
        "paper's test, gives braking events only.",
    )

    def validate(self) -> None:
        """Require a sprung mass, that is, wheels lighter than the vehicle, and a known axle."""
        if self.driven_axle not in DRIVEN_AXLES:
            msg = (
                f'vehicle.driven_axle must be one of {list(DRIVEN_AXLES)!r}, '
                f'got {self.driven_axle!r}'
            )
            raise ConfigError(msg)
        if 4.0 * self.wheel_mass_kg >= self.mass_kg:
            msg = (
                f'vehicle.wheel_mass_kg ({self.wheel_mass_kg!r}) times 4 must be below '
                f'vehicle.mass_kg ({self.mass_kg!r})'
            )
            raise ConfigError(msg)

    @property
    def driven_columns(self) -> tuple[int, ...]:
        """Columns (FL, FR, RL, RR order) of the driven wheels; empty for ``none``."""
        return DRIVEN_COLUMNS[self.driven_axle]

    @property
    def wheelbase_m(self) -> float:
        """Distance between the axles, m."""
        return self.cg_to_front_m + self.cg_to_rear_m

    @property
    def sprung_mass_kg(self) -> float:
        """Body mass carried by the springs, kg."""
        return self.mass_kg - 4.0 * self.wheel_mass_kg


@dataclass(frozen=True)
class WheelParams(ParamGroup):
    """Which wheel is which: names in FL, FR, RL, RR order, braked and reference wheels."""

    prefix: ClassVar[str] = 'wheels'

    names: tuple[str, ...] = param(
        DEFAULT_WHEEL_NAMES, 'Joint names of the wheels in FL, FR, RL, RR order.'
    )
    braked: tuple[str, ...] = param(
        ('wheel_fl',), 'Wheels whose slip curve is estimated (the braked wheels).'
    )
    reference: tuple[str, ...] = param(
        ('wheel_rl', 'wheel_rr'), 'Free-rolling wheels that give the velocity reference; '
        'empty when every wheel brakes: the ground speed then comes from the state estimator, '
        'as with observer.use_reference_speed.'
    )

    def validate(self) -> None:
        """Require four distinct names and braked/reference wheels among them.

        ``reference`` may be empty (every wheel brakes): the ground speed then
        comes from the state estimator (`EstimatorConfig.uses_state_estimator`).
        """
        if len(self.names) != 4 or len(set(self.names)) != 4:
            msg = f'wheels.names must hold 4 distinct names, got {list(self.names)!r}'
            raise ConfigError(msg)
        for key in ('braked', 'reference'):
            chosen = getattr(self, key)
            unknown = [n for n in chosen if n not in self.names]
            if (not chosen and key == 'braked') or unknown:
                msg = f'wheels.{key} must name wheels of wheels.names, got {list(chosen)!r}'
                raise ConfigError(msg)
        if set(self.braked) & set(self.reference):
            msg = (
                f'wheels.braked {list(self.braked)!r} and wheels.reference '
                f'{list(self.reference)!r} must not share a wheel'
            )
            raise ConfigError(msg)

    def index(self, name: str) -> int:
        """Return the column of wheel ``name``."""
        return self.names.index(name)

    @property
    def braked_index(self) -> tuple[int, ...]:
        """Columns of the braked wheels."""
        return tuple(self.names.index(n) for n in self.braked)

    @property
    def reference_index(self) -> tuple[int, ...]:
        """Columns of the reference wheels."""
        return tuple(self.names.index(n) for n in self.reference)

    @property
    def free_index(self) -> tuple[int, ...]:
        """Columns of the wheels that are not braked."""
        return tuple(i for i, n in enumerate(self.names) if n not in self.braked)


@dataclass(frozen=True)
class IngestionParams(ParamGroup):
    """Checks on incoming wheel-speed messages before they reach the estimator."""

    prefix: ClassVar[str] = 'ingestion'

    source: str = param(
        'velocity', "Which JointState field holds the wheels: 'velocity' (rad/s) or "
        "'position' (cumulative angle, rad)."
    )
    max_speed_radps: float = param(
        400.0, 'Speeds above this are absurd and dropped, rad/s.', low=1.0, high=10000.0
    )
    nominal_rate_hz: float = param(
        100.0, 'Expected message rate; faster bursts are thinned to it, Hz.', low=1.0,
        high=10000.0,
    )
    max_gap_s: float = param(
        0.1, 'A longer silence between messages is counted as a gap, s.', low=0.001, high=60.0
    )

    def validate(self) -> None:
        """Require a known source field."""
        if self.source not in ('velocity', 'position'):
            msg = f"ingestion.source must be 'velocity' or 'position', got {self.source!r}"
            raise ConfigError(msg)


@dataclass(frozen=True)
class ObserverParams(ParamGroup):
    """Slip, acceleration and force observer settings (Eq. 4, 10, 11)."""

    prefix: ClassVar[str] = 'observer'

    derivative_window: int = param(
        41, 'Savitzky-Golay differentiator window, samples (odd).', low=3, high=201, integer=True
    )
    derivative_polyorder: int = param(
        2, 'Savitzky-Golay polynomial order.', low=1, high=6, integer=True
    )
    matched_slip: bool = param(
        True, 'Average each point\'s slip over the differentiator\'s window with the weights '
        'its derivative gives the deceleration (core/acceleration.py matched_taps), so that '
        'slip and mu pass through one filter.',
    )
    use_imu: bool = param(False, 'Take the acceleration from /vehicle/imu instead of wheels.')
    use_reference_speed: bool = param(
        False, 'Take the ground speed from the state estimator, which fuses '
        '/vehicle/reference_speed, the IMU and the wheels, instead of the reference wheels.'
    )
    reference_noise_mps: float = param(
        0.03, 'Standard deviation of /vehicle/reference_speed, m/s.', low=1e-4, high=10.0
    )
    reference_latency_s: float = param(
        0.0, 'A reference speed stamped t describes the ground speed at t minus this, s.',
        low=0.0, high=2.0,
    )
    reference_timeout_s: float = param(
        0.5, 'Without a reference speed for this long, the least-slipping wheel corrects '
        'the ground speed, s.', low=0.01, high=60.0,
    )
    imu_noise_mps2: float = param(
        0.05, 'Standard deviation of the IMU forward acceleration, m/s^2.', low=1e-4, high=10.0
    )
    max_speed_std_mps: float = param(
        0.15, 'A braking whose ground-speed standard deviation exceeds this is undecided, m/s.',
        low=1e-4, high=100.0,
    )
    min_speed_mps: float = param(
        2.0, 'Below this ground speed no slip is computed, m/s.', low=0.1, high=50.0
    )
    max_gap_s: float = param(
        0.1, 'A gap in the wheel speeds longer than this restarts the filters, s.',
        low=0.001, high=10.0,
    )
    max_wheel_accel_radps2: float = param(
        2000.0, 'A wheel speed that changes faster than this since the last sample is a '
        'glitch and skipped (three in a row are taken as real), rad/s^2.',
        low=10.0, high=1e6,
    )
    tone_ring_correction: bool = param(
        True, 'Learn the tooth-spacing errors of each tone ring online and cancel them '
        '(core/tonering.py): they are periodic in wheel angle.',
    )
    tone_ring_state_file: str = param(
        '', 'File that keeps the learnt tone rings across restarts of the slip estimator '
        'node, written atomically when they change and reloaded at start; empty keeps them '
        'in memory only. evaluate starts each bag from it (and only reads it).',
        read_only=True,
    )
    tone_ring_teeth: int = param(
        50, 'Teeth per revolution of the ABS tone rings, for the tone-ring correction.',
        low=4, high=1000, integer=True,
    )

    def validate(self) -> None:
        """Require an odd window longer than the polynomial order."""
        if self.derivative_window % 2 == 0 or self.derivative_window <= self.derivative_polyorder:
            msg = (
                'observer.derivative_window must be odd and above observer.derivative_polyorder,'
                f' got {self.derivative_window!r} and {self.derivative_polyorder!r}'
            )
            raise ConfigError(msg)


@dataclass(frozen=True)
class EventParams(ParamGroup):
    """Segmentation of braking events in the stream of (mu, s) pairs."""

    prefix: ClassVar[str] = 'events'

    mu_start: float = param(
        0.1, 'An event starts when |mu| first exceeds this.', low=0.005, high=0.5
    )
    mu_end: float = param(0.03, 'An event ends after |mu| stays below this.', low=0.0, high=0.5)
    release_hold_s: float = param(
        0.2, 'How long |mu| must stay below events.mu_end to end an event, s.', low=0.0, high=5.0
    )
    pre_roll_s: float = param(
        0.3, 'Samples this long before the start join the event, s.', low=0.0, high=5.0
    )
    slip_lock: float = param(
        0.15, 'An event ends when |s| exceeds this (wheel locking).', low=0.01, high=1.0
    )
    max_gap_s: float = param(
        0.1, 'A gap in the samples longer than this ends an event, s.', low=0.001, high=10.0
    )
    min_duration_s: float = param(
        0.2, 'Shorter events are discarded, s.', low=0.0, high=10.0
    )
    min_demand: float = param(
        0.15, 'Events whose largest |mu| stays below this are discarded as noise.',
        low=0.0, high=2.0,
    )

    def validate(self) -> None:
        """Require the end threshold below the start threshold (hysteresis)."""
        if self.mu_end >= self.mu_start:
            msg = (
                f'events.mu_end ({self.mu_end!r}) must be below events.mu_start '
                f'({self.mu_start!r})'
            )
            raise ConfigError(msg)


@dataclass(frozen=True)
class RegressionParams(ParamGroup):
    """Recursive least squares of s = mu/k + delta (Eq. 6-7)."""

    prefix: ClassVar[str] = 'regression'

    forgetting: float = param(
        1.0, 'RLS forgetting factor lambda; 1 weighs all samples equally.', low=0.5, high=1.0
    )
    initial_covariance: float = param(
        1e6, 'Initial RLS covariance P0 = p0 I.', low=1.0, high=1e12
    )
    min_points: int = param(
        10, 'Fewer samples than this give no slope.', low=2, high=100000, integer=True
    )


@dataclass(frozen=True)
class ClassifierParams(ParamGroup):
    """Thresholds that map k_cut at mu_cut to a surface and a mu_max estimate."""

    prefix: ClassVar[str] = 'classifier'

    mu_cut: float = param(0.4, 'Friction demand at which the decision is taken.', low=0.05,
                          high=1.5)
    surfaces: tuple[str, ...] = param(('lubricated', 'dry'), 'Surface classes, by rising k.')
    mu_max: tuple[float, ...] = param((0.6, 1.0), 'mu_max of each class.', low=0.01, high=2.0)
    # defaults: `tirefriction calibrate --carry-rings` on the simulated paper vehicle
    # (campaign seed 1); slopes differ between vehicles and tyres, so calibrate for each
    # real one
    k_mean: tuple[float, ...] = param(
        (21.1, 30.1), 'Mean k_cut of each class, from calibration.', low=0.1, high=1e4
    )
    k_std: tuple[float, ...] = param(
        (2.2, 3.5), 'Standard deviation of k_cut in each class.', low=1e-6, high=1e4
    )
    k_threshold: tuple[float, ...] = param(
        (23.0,), 'Class boundaries on k_cut, rising; one fewer than classes.', low=0.1, high=1e4
    )
    method: str = param(
        'shape', "Decision rule: 'paper' (k_cut against the thresholds, the paper's method), "
        "'likelihood' (class likelihoods of k_cut with its own k_std; abstains when unsure) "
        "or 'shape' (class likelihoods of the slope k_cut and the slip curve's curvature "
        'below mu_cut, with their own uncertainty; abstains when unsure).'
    )
    k_noise_std: float = param(
        0.0, 'Typical slope standard deviation k_std of the calibration events (inside '
        'classifier.k_std); a poorer fit widens the likelihoods.', low=0.0, high=1e4,
    )
    change_hazard: float = param(
        0.05, 'Probability that the road changes between two brakings, for the fused road '
        'belief of a drive.', low=1e-4, high=0.99,
    )
    min_probability: float = param(
        0.6, "With methods 'likelihood' and 'shape', a class less probable than this is "
        'undecided.', low=0.5, high=1.0,
    )
    pool_track: bool = param(
        True, "With methods 'likelihood' and 'shape', decide a braking of a wheel with the "
        'evidence of the wheel in its track from the same braking too (front-left with '
        'rear-left, front-right with rear-right: one road under both; core/tracks.py). Only '
        'when both brake, as when every wheel does.',
    )
    # defaults: the paper vehicle's calibration campaign (seed 1) at mu_cut 0.4; priors and
    # sharpness are left neutral
    shape_mean: tuple[float, ...] = param(
        (3.0480, 0.03682, 3.4100, 0.01468), "Mean (log k_cut, curvature b of |s| = a|mu| + "
        "b mu^2 + delta) in each class, two values per class (method 'shape'; without two per "
        "class, it decides from k as 'likelihood' does).",
        low=-1e3, high=1e3,
    )
    shape_cov: tuple[float, ...] = param(
        (0.009614, -9.143e-07, 3.290e-05), "Covariance (var log k, cov, var b) of one class's "
        "(log k_cut, b) around its mean, shared by the classes and shrunk towards its diagonal "
        "(method 'shape').", low=-1e3, high=1e3,
    )
    shape_noise_cov: tuple[float, ...] = param(
        (0.0006172, 0.0, 5.262e-06), "Typical variance (var log k, 0, var b) of the calibration "
        "events' own (log k_cut, b), inside classifier.shape_cov; a poorer fit widens the "
        'likelihoods.', low=-1e3, high=1e3,
    )
    shape_shrinkage: float = param(
        0.0, "Calibration of method 'shape': the least weight of the diagonal in the shared "
        'covariance (0 the sample covariance, 1 its diagonal); the data\'s own weight '
        '(Schaefer-Strimmer) when larger, so that a few brakings give a well-conditioned one.',
        low=0.0, high=1.0,
    )
    trust_curvature: bool = param(
        True, "Calibration of method 'shape': keep the curvature below mu_cut always, as "
        'observer.tone_ring_correction and observer.matched_slip make it informative, and '
        'let the label-free calibration find the classes with it as well as with the slope '
        '(at a mu_cut of 0.4 or more). '
        'False keeps it only where the calibration events, each judged by the classes of the '
        'others, score better with it than with the slope alone (on a few dozen brakings that '
        'test is noisy, and it rightly drops a curvature that the tone rings blur, and '
        'wrongly one that the refinements make informative), and the label-free classes '
        'are found by the slope alone.',
    )
    prior: tuple[float, ...] = param(
        (0.5, 0.5), "Prior probability of each class (method 'shape'), from calibration: the "
        'labelled share, or the mixture weight; equal priors when it does not hold one per '
        'class.', low=1e-6, high=1.0,
    )
    shape_sharpness: float = param(
        1.0, "Method 'shape': the factor on the class log-likelihoods (Platt's slope), from "
        'calibration: below 1 where the Gaussian classes are surer than the left-out '
        'calibration events bear out.', low=0.01, high=100.0,
    )
    unlabelled_gap_std: float = param(
        0.1, "Label-free calibration of method 'shape': the standard deviation of the prior "
        'on the gap in log k_cut between neighbouring classes, centred on the gap of the '
        "classifier.k_mean it starts from (the shipped ones: the paper vehicle's).",
        low=1e-3, high=10.0,
    )
    max_undecided: float = param(
        0.06, "Calibration of method 'shape': classifier.min_probability is lowered until at "
        'most this share of the calibration events, each judged by the classes of the '
        'others, is undecided.', low=0.0, high=1.0,
    )

    def validate(self) -> None:
        """Require a known method, one value per class and rising boundaries."""
        if self.method not in CLASSIFIER_METHODS:
            msg = (
                f'classifier.method must be one of {list(CLASSIFIER_METHODS)!r}, '
                f'got {self.method!r}'
            )
            raise ConfigError(msg)
        n = len(self.surfaces)
        if n < 2:
            msg = f'classifier.surfaces must hold at least 2 classes, got {list(self.surfaces)!r}'
            raise ConfigError(msg)
        for key in ('mu_max', 'k_mean', 'k_std'):
            if len(getattr(self, key)) != n:
                msg = (
                    f'classifier.{key} must hold {n} values, one per surface, '
                    f'got {list(getattr(self, key))!r}'
                )
                raise ConfigError(msg)
        if len(self.k_threshold) != n - 1 or list(self.k_threshold) != sorted(self.k_threshold):
            msg = (
                f'classifier.k_threshold must hold {n - 1} rising values, '
                f'got {list(self.k_threshold)!r}'
            )
            raise ConfigError(msg)
        if len(self.shape_mean) % 2:
            msg = (
                f'classifier.shape_mean must hold two values per surface, '
                f'got {list(self.shape_mean)!r}'
            )
            raise ConfigError(msg)
        for key in ('shape_cov', 'shape_noise_cov'):
            va, cab, vb = (list(getattr(self, key)) + [math.nan] * 3)[:3]
            if len(getattr(self, key)) != 3 or not (va >= 0 and vb >= 0
                                                     and cab * cab <= va * vb):
                msg = (
                    f'classifier.{key} must be a covariance (var, cov, var), '
                    f'got {list(getattr(self, key))!r}'
                )
                raise ConfigError(msg)
        if len(set(self.surfaces)) != n:
            msg = f'classifier.surfaces must be distinct, got {list(self.surfaces)!r}'
            raise ConfigError(msg)
        # classes are ordered by rising k: a higher slope means a grippier road
        for key in ('k_mean', 'mu_max'):
            values = list(getattr(self, key))
            if any(b <= a for a, b in itertools.pairwise(values)):
                msg = (
                    f'classifier.{key} must rise with the classes {list(self.surfaces)!r} '
                    f'(ordered by rising k), got {values!r}'
                )
                raise ConfigError(msg)


@dataclass(frozen=True)
class BaselineParams(ParamGroup):
    """The classifier node's label-free baseline: classes learnt from the brakings it sees."""

    prefix: ClassVar[str] = 'baseline'

    learn: bool = param(
        False, "Learn the vehicle's classes (classifier.k_mean, k_std, k_threshold, "
        'k_noise_std, and for method shape its shape_* statistics, prior and '
        'min_probability) from the brakings the classifier node sees, without labels '
        '(the fits of calibrate --unlabelled), and decide with them.',
    )
    state_file: str = param(
        '', 'File that keeps the learnt baseline across restarts, written atomically after '
        'each refit and reloaded at start; empty keeps it in memory only.', read_only=True,
    )
    min_brakings: int = param(
        20, 'Brakings with a slope at classifier.mu_cut before the first fit.', low=4,
        high=100000, integer=True,
    )
    window: int = param(
        200, 'The newest slopes the fit uses: older ones leave, so the baseline follows '
        'tyre wear, pressure and temperature.', low=4, high=100000, integer=True,
    )

    def validate(self) -> None:
        """Require a window that can hold the first fit."""
        if self.window < self.min_brakings:
            msg = (f'baseline.window ({self.window}) must be at least baseline.min_brakings '
                   f'({self.min_brakings})')
            raise ConfigError(msg)


@dataclass(frozen=True)
class TractionParams(ParamGroup):
    """The decision on traction events, at their own friction demand.

    Ordinary acceleration reaches a demand of only 0.1 to 0.3, so traction
    events are decided at a lower mu_cut than brakings, with class slopes
    calibrated there; the surfaces and their mu_max are those of
    ``classifier``. Traction slip and force are positive (the driven wheel
    turns faster than the ground), braking slip and force negative; the slope
    k of s = mu/k + delta is positive for both.
    """

    prefix: ClassVar[str] = 'traction'

    # defaults: `calibrate` on the simulated front-wheel-drive paper vehicle (accuracy
    # scenario traction_fwd, seed 1, acceleration from the IMU), the rings carried from
    # event to event
    mu_cut: float = param(
        0.15, 'Friction demand at which a traction event is decided.', low=0.05, high=1.5
    )
    k_mean: tuple[float, ...] = param(
        (27.4, 34.7), 'Mean k_cut of each class at traction.mu_cut, from calibration.',
        low=0.1, high=1e4,
    )
    k_std: tuple[float, ...] = param(
        (2.3, 4.7), 'Standard deviation of k_cut in each class at traction.mu_cut.',
        low=1e-6, high=1e4,
    )
    k_threshold: tuple[float, ...] = param(
        (30.8,), 'Class boundaries on k_cut at traction.mu_cut, rising; one fewer than classes.',
        low=0.1, high=1e4,
    )
    k_noise_std: float = param(
        1.1, 'Typical slope standard deviation k_std of the traction calibration events.',
        low=0.0, high=1e4,
    )


GROUPS: tuple[type[ParamGroup], ...] = (
    VehicleParams,
    WheelParams,
    IngestionParams,
    ObserverParams,
    EventParams,
    RegressionParams,
    ClassifierParams,
    BaselineParams,
    TractionParams,
)


@dataclass(frozen=True)
class EstimatorConfig:
    """Every parameter group of the estimator, as one validated value."""

    vehicle: VehicleParams = field(default_factory=VehicleParams)
    wheels: WheelParams = field(default_factory=WheelParams)
    ingestion: IngestionParams = field(default_factory=IngestionParams)
    observer: ObserverParams = field(default_factory=ObserverParams)
    events: EventParams = field(default_factory=EventParams)
    regression: RegressionParams = field(default_factory=RegressionParams)
    classifier: ClassifierParams = field(default_factory=ClassifierParams)
    baseline: BaselineParams = field(default_factory=BaselineParams)
    traction: TractionParams = field(default_factory=TractionParams)

    def __post_init__(self) -> None:
        """Require reference wheels that are not driven, and traction values per class."""
        if self.vehicle.driven_columns:
            self.traction_classifier()
        driven = {self.wheels.names[i] for i in self.vehicle.driven_columns}
        if driven & set(self.wheels.reference):
            msg = (
                f'vehicle.driven_axle {self.vehicle.driven_axle!r} drives wheels.reference '
                f'{list(self.wheels.reference)!r}: the reference wheels must roll freely '
                '(name the other axle, or none with a reference speed)'
            )
            raise ConfigError(msg)

    @property
    def driven_wheels(self) -> tuple[str, ...]:
        """Names of the driven wheels, whose traction events are estimated."""
        return tuple(self.wheels.names[i] for i in self.vehicle.driven_columns)

    def traction_classifier(self) -> ClassifierParams:
        """The ``classifier`` group with the ``traction`` decision values in place.

        Classes, method and belief settings stay those of ``classifier``;
        the ``shape`` method's classes are calibrated on brakings at
        ``classifier.mu_cut``, so traction events take the paper's threshold
        on k_cut (``paper``) in its place: at a traction demand it decides
        nearly every event, and with fewer errors than the slope likelihoods.
        """
        t = self.traction
        n = len(self.classifier.surfaces)
        if not (len(t.k_mean) == len(t.k_std) == n and len(t.k_threshold) == n - 1):
            msg = (
                f'traction.k_mean, traction.k_std and traction.k_threshold must hold {n}, {n} '
                f'and {n - 1} values for the classes {list(self.classifier.surfaces)!r}'
            )
            raise ConfigError(msg)
        method = 'paper' if self.classifier.method == 'shape' else self.classifier.method
        return dataclasses.replace(
            self.classifier, mu_cut=t.mu_cut, k_mean=t.k_mean, k_std=t.k_std,
            k_threshold=t.k_threshold, k_noise_std=t.k_noise_std, method=method,
        )

    @property
    def uses_state_estimator(self) -> bool:
        """Whether the ground speed comes from the state estimator of `core.state`.

        It does with ``observer.use_reference_speed``, and whenever
        ``wheels.reference`` is empty (every wheel brakes): no wheel rolls
        freely then. The two groups live in different nodes, so an empty
        reference is not refused for want of the observer's flag.
        """
        return self.observer.use_reference_speed or not self.wheels.reference

    @classmethod
    def from_flat(cls, values: Mapping[str, Any]) -> EstimatorConfig:
        """Build from dotted names.

        Names outside the estimator's groups (a node's topic settings, say) are
        ignored; a misspelt name inside a group is an error.
        """
        prefixes = {group.prefix for group in GROUPS}
        known = {name for group in GROUPS for name, _, _ in group.specs()}
        unknown = sorted(k for k in values if k.split('.')[0] in prefixes and k not in known)
        if unknown:
            msg = f'unknown parameters {unknown!r}'
            raise ConfigError(msg)
        groups: dict[str, Any] = {g.prefix: g.from_flat(values) for g in GROUPS}
        return cls(**groups)

    def to_flat(self) -> dict[str, Any]:
        """Return every parameter as a dotted name."""
        out: dict[str, Any] = {}
        for group in GROUPS:
            out.update(getattr(self, group.prefix).to_flat())
        return out

    def replace(self, **groups: ParamGroup) -> EstimatorConfig:
        """Return a copy with some groups replaced."""
        changes: dict[str, Any] = dict(groups)
        return dataclasses.replace(self, **changes)
