"""`tirefriction accuracy`: every method side by side on the same seeded data.

Each scenario is the paper's vehicle under another protocol; all of them
draw their brakings from the same seeds:

* ``paper``: the paper's test, the front-left wheel braked, the rear
  wheels rolling freely as the velocity reference;
* ``all_wheel_reference``: every wheel brakes with the brake distribution
  ``vehicle.brake_front_share``, and a GNSS/radar ground speed comes at
  20 Hz with 0.03 m/s noise;
* ``all_wheel_torque``: the same, and the brake torque of every wheel is
  published, so each wheel's force comes from its own dynamics;
* ``observer_only``: every wheel brakes, and there is no reference speed: the
  ground speed is the observer's, from the IMU and the least-slipping wheel;
* ``traction_fwd``: no braking at all. The car is front-wheel driven
  (``vehicle.driven_axle: front``) and accelerates with a friction demand of
  0.1 to 0.3, as ordinary driving does; the front wheels' slip is taken
  against the rear wheels', and the traction events are decided at their own
  demand (`TRACTION_MU_CUTS`). Its table stands beside the brakings' one.

Beside them, `surface_change_drives` scores the fused road belief on drives
whose road changes, dry -> soapy -> dry (``config/campaign_surface_change.yaml``).

Every method is calibrated on one labelled campaign (its own seed) and
scored on the others, per braked wheel, at each mu_cut: the error among the
decided events, the share left undecided, and the Brier score of the
probability of the high-friction class.
"""

from __future__ import annotations

import dataclasses
import math
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from tirefriction_ros.core.classifier import (
    CLASS_MU_CUT,
    LikelihoodClassifier,
    ShapeClassifier,
    SurfaceClassifier,
    calibrate_classifier,
    calibrate_shape,
    calibrate_shape_unlabelled,
    calibrate_unlabelled,
    make_classifier,
)
from tirefriction_ros.core.errors import ConfigError, EstimationError
from tirefriction_ros.core.estimator import (
    classes_at_cut,
    evidence_stamp,
    features_at,
    fit_samples,
)
from tirefriction_ros.core.params import WheelParams
from tirefriction_ros.core.pipeline import estimate_recording
from tirefriction_ros.core.regression import (
    NO_CURVATURE,
    CurvatureFit,
    fit_slip_curvature,
    slip_slope_std,
)
from tirefriction_ros.core.tonering import RingMemory
from tirefriction_ros.core.tracks import TrackEvidence, track_partner
from tirefriction_ros.sim.drive import join_events
from tirefriction_ros.sim.scenario import Campaign, EventSpec, SimulatedEvent, simulate_event
from tirefriction_ros.tools.progress import Progress

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence
    from pathlib import Path

    from tirefriction_ros.core.classifier import UnlabelledClasses
    from tirefriction_ros.core.estimator import EventEstimate
    from tirefriction_ros.core.params import ClassifierParams, EstimatorConfig
    from tirefriction_ros.core.recording import VehicleRecording

#: The mu_cut values of the summary table.
TABLE_MU_CUTS = (0.2, 0.3, 0.4)
#: The friction demands of the error-versus-demand plot.
DEMANDS = (0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5)
#: The methods: ``classifier.method`` calibrated on labels, and ``unlabelled``, the
#: default method ('shape') learnt by `calibrate_unlabelled` and
#: `calibrate_shape_unlabelled` (the calibration's truth unseen).
METHODS = ('paper', 'likelihood', 'shape', 'unlabelled')
#: The scenarios, in the order of the report.
SCENARIOS = ('paper', 'all_wheel_reference', 'all_wheel_torque', 'observer_only',
             'traction_fwd')
#: The traction scenario, and the mu_cut values of its table and plot.
TRACTION_SCENARIO = 'traction_fwd'
TRACTION_MU_CUTS = (0.1, 0.15, 0.2)
#: Its peak friction demands (ordinary acceleration) and throttle ramp times, s.
TRACTION_DEMAND = (0.1, 0.3)
TRACTION_RAMP_S = (0.5, 1.0)
#: The pseudo-scenario of the surface-change drives (`surface_change_drives`).
DRIVES = 'surface_change'
#: Seed of the labelled campaign every method is calibrated on.
CALIBRATION_SEED = 1
#: The reference stream of the all-wheel scenarios: rate, Hz, and noise, m/s.
REFERENCE_RATE_HZ = 20.0
REFERENCE_NOISE_MPS = 0.03
#: With every wheel braking, the front wheels need more torque to lock (load transfer).
ALL_WHEEL_LOCK_FACTOR = 1.6
#: Brakings on each stretch of road of the surface-change drives.
STRETCH_BRAKINGS = 5
#: The brakings right after a change that the fused belief may still get wrong.
SETTLE_BRAKINGS = 2
#: Seconds between one braking's last sample and the next braking's first on a drive.
DRIVE_GAP_S = 3.0
#: Campaigns whose brakings ``unlabelled`` learns from, the labelled calibration campaign
#: first. A vehicle brakes on unknown roads every day, so it has many more brakings without
#: labels than with, and a mixture needs more events than a labelled fit.
UNLABELLED_CAMPAIGNS = 9


def check_calibration_seed(calibration_seed: int, test_seeds: Sequence[int]) -> None:
    """Refuse a calibration campaign that is also scored.

    Raises
    ------
    ConfigError
        If ``calibration_seed`` is one of ``test_seeds``.
    """
    if calibration_seed in test_seeds:
        msg = f'calibration seed {calibration_seed} is one of the test seeds {list(test_seeds)!r}'
        raise ConfigError(msg)


def scenario_setup(
    name: str, campaign: Campaign, config: EstimatorConfig
) -> tuple[Campaign, EstimatorConfig]:
    """The campaign and the estimator configuration of scenario ``name``.

    Raises
    ------
    ValueError
        If ``name`` is not a scenario.
    """
    if name not in SCENARIOS:
        msg = f'scenario must be one of {list(SCENARIOS)!r}, got {name!r}'
        raise ValueError(msg)
    if name == 'paper':
        return campaign, config
    names = campaign.wheels.names
    wheels = WheelParams(names=names, braked=names, reference=())
    sensors = dataclasses.replace(
        campaign.sensors,
        reference_rate_hz=0.0 if name == 'observer_only' else REFERENCE_RATE_HZ,
        reference_noise_mps=REFERENCE_NOISE_MPS,
        brake_torque=name == 'all_wheel_torque',
    )
    all_wheel = dataclasses.replace(
        campaign, wheels=wheels, sensors=sensors, lock_torque_factor=ALL_WHEEL_LOCK_FACTOR
    )
    observer = dataclasses.replace(
        config.observer, use_reference_speed=True, reference_noise_mps=REFERENCE_NOISE_MPS
    )
    return all_wheel, dataclasses.replace(
        config, wheels=wheels, observer=observer, vehicle=campaign.vehicle
    )


@dataclass(frozen=True)
class WheelEvent:
    """The main (highest-demand) event of one wheel in one braking, with its truth."""

    seed: int
    bag: str
    wheel: str
    truth_mu_max: float
    estimate: EventEstimate

    def slope_at(self, mu_cut: float, lag: int) -> tuple[float, float]:
        """k_cut and its k_std at ``mu_cut``; NaN where the demand never got there."""
        e = self.estimate
        if not e.demand >= mu_cut:
            return math.nan, math.nan
        fit = e.curve.fit_at(mu_cut)
        behind = fit_samples(e.samples, fit.mu_cut)
        k_std = slip_slope_std([x.mu for x in behind], [x.s for x in behind], lag)
        return fit.k, k_std

    def shape_at(self, mu_cut: float, lag: int) -> CurvatureFit:
        """The curvature fit at ``mu_cut``; `NO_CURVATURE` where the demand never got there."""
        e = self.estimate
        if not e.demand >= mu_cut:
            return NO_CURVATURE
        behind = fit_samples(e.samples, e.curve.fit_at(mu_cut).mu_cut)
        return fit_slip_curvature([x.mu for x in behind], [x.s for x in behind], lag)

    def usable(self, max_speed_std_mps: float) -> bool:
        """Whether the ground speed behind the event was good enough."""
        return self.estimate.speed_std_mps <= max_speed_std_mps


def strip_recording(recording: VehicleRecording, name: str) -> VehicleRecording:
    """The recording as scenario ``name`` sees it: without the aids it does not have.

    The all-wheel scenarios share their simulated brakings, which carry
    every aid; the reference speed and the brake torque come from random
    streams of their own, so leaving them out leaves the rest as it was.
    """
    changes: dict[str, Any] = {}
    if name != 'all_wheel_torque':
        changes.update(brake_stamps_ns=np.zeros(0, np.int64), brake_nm=np.zeros((0, 4)))
    if name == 'observer_only':
        changes.update(ref_stamps_ns=np.zeros(0, np.int64), ref_speed_mps=np.zeros(0))
    return dataclasses.replace(recording, **changes)


def _run_one(
    args: tuple[Campaign, EventSpec, dict[str, EstimatorConfig]],
    rings: dict[str, RingMemory] | None = None,
) -> dict[str, list[WheelEvent]]:
    campaign, spec, configs = args
    simulated = simulate_event(campaign, spec)
    truth = simulated.label['mu_max_by_wheel']
    out: dict[str, list[WheelEvent]] = {}
    kind = 'traction' if campaign.manoeuvre == 'traction' else 'braking'
    for name, config in configs.items():
        memory = None if rings is None else rings.setdefault(
            name, RingMemory(config.observer.tone_ring_teeth, len(config.wheels.names)))
        estimates, _ = estimate_recording(strip_recording(simulated.recording, name), config,
                                          ring_memory=memory)
        best: dict[str, EventEstimate] = {}
        for e in estimates:
            if e.kind != kind:
                continue
            if e.wheel not in best or e.demand > best[e.wheel].demand:
                best[e.wheel] = e
        out[name] = [WheelEvent(campaign.seed, spec.name, w, float(truth[w]), e)
                     for w, e in best.items()]
    return out


def _corrects_rings(configs: dict[str, EstimatorConfig]) -> bool:
    """Whether any scenario corrects the tone rings (and so keeps a ring memory)."""
    return any(c.observer.tone_ring_correction for c in configs.values())


def _run_events(
    args: tuple[Campaign, list[EventSpec], dict[str, EstimatorConfig]],
) -> list[dict[str, list[WheelEvent]]]:
    """Some of a campaign's events in order; each scenario's tone-ring memory carries along."""
    campaign, specs, configs = args
    rings: dict[str, RingMemory] | None = {} if _corrects_rings(configs) else None
    return [_run_one((campaign, spec, configs), rings) for spec in specs]


def run_events(
    campaign: Campaign, configs: dict[str, EstimatorConfig], seeds: Sequence[int], *,
    jobs: int | None = None, label: str = 'accuracy', quiet: bool = False,
) -> dict[str, dict[int, list[WheelEvent]]]:
    """Simulate the campaign at each seed once, and estimate it with each scenario's config.

    Where a config corrects the tone rings, each seed's events run in order,
    in one task, and the rings learnt from a braking carry to the next (a
    vehicle keeps its rings); otherwise every event is a task of its own.

    Returns ``{scenario: {seed: events}}``, every braked wheel's main event.
    """
    chained = _corrects_rings(configs)
    tasks = []
    for seed in seeds:
        seeded = dataclasses.replace(campaign, seed=seed)
        if chained:
            tasks.append((seeded, seeded.events(), configs))
        else:
            tasks.extend((seeded, [spec], configs) for spec in seeded.events())
    bar = None if quiet else Progress(label, len(tasks))
    out: dict[str, dict[int, list[WheelEvent]]] = {
        name: {seed: [] for seed in seeds} for name in configs
    }
    workers = min(jobs or os.cpu_count() or 1, len(tasks))
    with ProcessPoolExecutor(workers) if workers > 1 else _Serial() as pool:
        for (seeded, specs, _), results in zip(tasks, pool.map(_run_events, tasks),
                                               strict=True):
            for events in results:
                for scenario, wheel_events in events.items():
                    out[scenario][seeded.seed].extend(wheel_events)
            if bar is not None:
                bar.advance(f'seed {seeded.seed}' if chained else specs[0].name)
    return out


def _truth_index(mu_max: float, params: ClassifierParams) -> int:
    return int(np.argmin(np.abs(np.asarray(params.mu_max) - mu_max)))


def calibrated(
    method: str, events: Sequence[WheelEvent], config: EstimatorConfig, mu_cut: float,
    classes: UnlabelledClasses | None = None,
) -> SurfaceClassifier:
    """The classifier of ``method``, calibrated on labelled ``events`` at ``mu_cut``.

    ``classes``: for ``unlabelled`` below `CLASS_MU_CUT`, the events' classes
    found there (`classes_at_cut`), when the caller has them; default found
    here.

    Raises
    ------
    EstimationError
        If a class has too few calibration events.
    """
    features = [features_at(config, e.estimate, mu_cut) for e in events]
    k = np.array([f[0] for f in features])
    k_std = np.array([f[1] for f in features])
    shape = [f[2] for f in features]
    template = dataclasses.replace(
        config.classifier, mu_cut=mu_cut,
        method='shape' if method == 'unlabelled' else method,
    )
    if method == 'unlabelled':
        # the shape's prior on the classes' gap comes from the template's k_mean
        if classes is None:
            classes = classes_at_cut(config.replace(classifier=template),
                                     [e.estimate for e in events])
        params = calibrate_shape_unlabelled(shape, template, k, k_std, classes=classes)
        params = calibrate_unlabelled(k, params, k_std)
    else:
        truth = np.array([e.truth_mu_max for e in events])
        params = calibrate_classifier(k, truth, template, k_std=k_std)
        if params.method == 'shape':
            params = calibrate_shape(shape, [_truth_index(t, params) for t in truth], params,
                                     k, k_std)
    return make_classifier(params)


#: One event's slope, its k_std and the curvature fit at a mu_cut (`WheelEvent.slope_at`,
#: `WheelEvent.shape_at`).
Features = tuple[float, float, CurvatureFit]


def track_evidence(
    classifier: LikelihoodClassifier, events: Sequence[WheelEvent],
    features: Sequence[Features], config: EstimatorConfig,
) -> list[TrackEvidence | None]:
    """Each event's evidence at the classifier's mu_cut, for its own and its partner's decision.

    As the estimator has it (`tirefriction_ros.core.tracks`): the classes'
    log-likelihoods of a usable slope, final from `evidence_stamp`; None
    without one. ``features`` are the events' own at the classifier's mu_cut.
    """
    mu_cut = classifier.params.mu_cut
    limit = config.observer.max_speed_std_mps
    out: list[TrackEvidence | None] = []
    for event, (k, k_std, shape) in zip(events, features, strict=True):
        e = event.estimate
        ready = evidence_stamp(e.samples, mu_cut, config.events)
        if not event.usable(limit) or ready is None or not (math.isfinite(k) and k > 0):
            out.append(None)
            continue
        log_like = classifier.log_likelihood(k, k_std, shape)
        out.append(TrackEvidence(event.wheel, e.t_start_ns, e.t_end_ns, ready,
                                 tuple(float(x) for x in log_like)))
    return out


def _track_partners(
    events: Sequence[WheelEvent], evidence: Sequence[TrackEvidence | None],
    names: Sequence[str],
) -> list[TrackEvidence | None]:
    """The evidence of each event's track partner in the same braking, where it joins."""
    index = {(e.seed, e.bag, e.wheel): i for i, e in enumerate(events)}
    out: list[TrackEvidence | None] = []
    for e in events:
        partner = track_partner(names, e.wheel)
        j = index.get((e.seed, e.bag, partner or ''))
        found = None if j is None else evidence[j]
        out.append(found if found is not None and found.joins(e.estimate) else None)
    return out


def score(
    classifier: SurfaceClassifier, events: Sequence[WheelEvent], config: EstimatorConfig,
) -> dict[str, Any]:
    """Error among the decided events, abstention and Brier score of ``events``.

    Every event counts: one whose demand never reached mu_cut, or whose
    ground speed was too uncertain, is undecided. Where both wheels of a
    track brake, each is decided with its partner's evidence too, as the
    estimator decides them (``classifier.pool_track``). The Brier score is
    over the events with a slope, of the probability of the highest class
    (the paper's rule gives 0 or 1).
    """
    params = classifier.params
    lag = config.observer.derivative_window
    limit = config.observer.max_speed_std_mps
    n = len(events)
    decided = wrong = 0
    brier: list[float] = []
    features = [(*e.slope_at(params.mu_cut, lag), e.shape_at(params.mu_cut, lag))
                for e in events]
    evidence: list[TrackEvidence | None] = [None] * n
    partners: list[TrackEvidence | None] = [None] * n
    if params.pool_track and isinstance(classifier, LikelihoodClassifier):
        evidence = track_evidence(classifier, events, features, config)
        partners = _track_partners(events, evidence, config.wheels.names)
    top = len(params.surfaces) - 1
    for event, (k, k_std, shape), own, partner in zip(events, features, evidence, partners,
                                                      strict=True):
        if not event.usable(limit):
            continue
        truth = _truth_index(event.truth_mu_max, params)
        if (own is not None and partner is not None
                and isinstance(classifier, LikelihoodClassifier)):
            both = [own.log_likelihood, partner.log_likelihood]
            brier.append(float((classifier.pooled_posterior(both)[-1] - (truth == top)) ** 2))
            decision = classifier.decide_pooled(both)
        else:
            decision = classifier.classify(k, event.estimate.demand, k_std, shape)
            if isinstance(classifier, ShapeClassifier):
                if math.isfinite(k) and k > 0:
                    brier.append(float((classifier.posterior(k, k_std, shape)[-1]
                                        - (truth == top)) ** 2))
            elif isinstance(classifier, LikelihoodClassifier):
                if math.isfinite(k) and k > 0:
                    brier.append(float((classifier.posterior(k, k_std)[-1]
                                        - (truth == top)) ** 2))
            elif decision.surface is not None:
                brier.append(float(decision.surface != params.surfaces[truth]))
        if decision.surface is None:
            continue
        decided += 1
        wrong += decision.surface != params.surfaces[truth]
    return {
        'events': n,
        'decided': decided,
        'wrong': int(wrong),
        'error': wrong / decided if decided else math.nan,
        'undecided': 1.0 - decided / n if n else math.nan,
        'brier': float(np.mean(brier)) if brier else math.nan,
    }


def _mean(values: Sequence[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.mean(finite)) if finite else math.nan


def evaluate_scenario(
    calibration: Sequence[WheelEvent], tests: dict[int, list[WheelEvent]],
    config: EstimatorConfig, methods: Sequence[str], mu_cuts: Sequence[float] | None = None,
    unlabelled: Sequence[WheelEvent] | None = None,
) -> dict[str, Any]:
    """Every method at every demand: pooled over the test seeds, and their per-seed mean.

    ``mu_cuts`` default: the table's and the plot's demands of the brakings.
    ``unlabelled``: the events ``unlabelled`` learns from, without their
    truth; default ``calibration``.
    """
    out: dict[str, Any] = {}
    pooled_events = [e for seed in tests for e in tests[seed]]
    cuts = sorted({*TABLE_MU_CUTS, *DEMANDS}) if mu_cuts is None else sorted(set(mu_cuts))
    for method in methods:
        by_demand: dict[str, Any] = {}
        learnt_from = (unlabelled if method == 'unlabelled' and unlabelled is not None
                       else calibration)
        # the label-free classes of every cut below CLASS_MU_CUT are those found there, once
        carried = None
        if method == 'unlabelled' and cuts[0] < CLASS_MU_CUT:
            below = config.replace(classifier=dataclasses.replace(config.classifier,
                                                                  mu_cut=cuts[0]))
            carried = classes_at_cut(below, [e.estimate for e in learnt_from])
        for mu_cut in cuts:
            key = f'{mu_cut:g}'
            try:
                classes = carried if mu_cut < CLASS_MU_CUT else None
                classifier = calibrated(method, learnt_from, config, mu_cut, classes)
            except (EstimationError, ConfigError) as err:
                # e.g. a class spread past the schema's range from near-singular low-demand fits
                by_demand[key] = {'calibration': str(err)}
                continue
            pooled = score(classifier, pooled_events, config)
            per_seed = [score(classifier, tests[s], config) for s in tests]
            pooled['error_mean_over_seeds'] = _mean([p['error'] for p in per_seed])
            pooled['error_by_seed'] = {str(s): p['error'] for s, p in zip(tests, per_seed,
                                                                         strict=True)}
            by_demand[key] = pooled
        out[method] = by_demand
    return out


def unlabelled_pools(
    calibration_seeds: Sequence[int], campaigns: int, test_seeds: Sequence[int],
    methods: Sequence[str],
) -> dict[int, list[int]]:
    """Each labelled calibration seed's unlabelled campaigns: ``campaigns`` seeds from it on.

    Empty when ``unlabelled`` is not among ``methods``.

    Raises
    ------
    ConfigError
        As `draw_seeds`.
    """
    if 'unlabelled' not in methods:
        return {}
    return {seed: draw_seeds(seed, campaigns, test_seeds, 'unlabelled campaigns')
            for seed in calibration_seeds}


def seeds_to_run(calibration_seeds: Sequence[int], pools: Mapping[int, Sequence[int]],
                 test_seeds: Sequence[int]) -> list[int]:
    """The calibration seeds, then the further seeds of the unlabelled pools, then the tests."""
    pooled = dict.fromkeys(s for seeds in pools.values() for s in seeds)
    extra = [s for s in pooled if s not in calibration_seeds]
    return [*calibration_seeds, *extra, *test_seeds]


def split_calibrations(
    by_seed: dict[int, list[WheelEvent]], calibration_seeds: Sequence[int],
    pools: Mapping[int, Sequence[int]],
) -> tuple[dict[int, list[WheelEvent]], dict[int, list[WheelEvent]]]:
    """Take the calibration seeds' and the pools' events out of ``by_seed``.

    Returns the labelled calibrations by seed, and by the same seeds the
    events of their unlabelled pools; ``by_seed`` keeps the test seeds.
    """
    known = {s: by_seed.pop(s) for s in seeds_to_run(calibration_seeds, pools, [])}
    calibrations = {s: known[s] for s in calibration_seeds}
    return calibrations, {s: [e for p in pool for e in known[p]] for s, pool in pools.items()}


def accuracy(
    campaign: Campaign, config: EstimatorConfig, *, seeds: Sequence[int] | None = None,
    scenarios: Sequence[str] = SCENARIOS, methods: Sequence[str] = METHODS,
    calibration_seed: int = CALIBRATION_SEED, jobs: int | None = None, quiet: bool = False,
    drives: Campaign | None = None, drive_seeds: Sequence[int] | None = None,
    vehicles: Mapping[str, Campaign] | None = None, calibration_draws: int = 1,
    unlabelled_campaigns: int = UNLABELLED_CAMPAIGNS,
) -> dict[str, Any]:
    """Run every scenario and method; return the JSON document.

    Parameters
    ----------
    campaign : Campaign
        The paper campaign: its vehicle, surfaces and seed.
    config : EstimatorConfig
        The estimator configuration of the paper protocol.
    seeds : sequence of int, optional
        Test seeds; default the campaign's seed and the four after it.
    scenarios, methods : sequence of str, optional
        Default all of them.
    calibration_seed : int, optional
        Seed of the labelled calibration campaign. Default 1.
    jobs : int, optional
        Processes; default one per core.
    quiet : bool, optional
        Draw no progress bar.
    drives : Campaign, optional
        The surface-change campaign; with it, ``surface_change`` in the
        document holds `surface_change_drives` of its seeds, with the classes
        calibrated on the labelled paper campaign (``calibration_seed``).
    drive_seeds : sequence of int, optional
        The drives' seeds; default the drive campaign's seed and the four after it.
    vehicles : mapping of str to Campaign, optional
        Further vehicles, scored by `vehicle_accuracy` under the paper's
        protocol with as many seeds. Default none.
    calibration_draws : int, optional
        Labelled calibration campaigns, from ``calibration_seed`` on: with more
        than one, the paper's protocol and each further vehicle also get
        ``calibration_draws`` (`draw_summary`), every method calibrated on
        each draw and scored on the same test seeds. Default 1.
    unlabelled_campaigns : int, optional
        Campaigns whose brakings ``unlabelled`` learns from, without their
        truth: each labelled calibration campaign and those after it
        (`unlabelled_pools`). The traction scenario's ``unlabelled`` learns
        from its calibration campaign alone. Default `UNLABELLED_CAMPAIGNS`.
    """
    scenarios = [n for n in scenarios if n != DRIVES]
    test_seeds = list(seeds) if seeds is not None else [campaign.seed + i for i in range(5)]
    draws = draw_seeds(calibration_seed, calibration_draws, test_seeds)
    document: dict[str, Any] = {
        'seeds': test_seeds, 'calibration_seed': calibration_seed,
        'unlabelled_seeds': unlabelled_pools([calibration_seed], unlabelled_campaigns,
                                             test_seeds, methods).get(calibration_seed, []),
        'methods': list(methods), 'mu_cuts': list(TABLE_MU_CUTS), 'scenarios': {},
    }
    paper_calibration: list[WheelEvent] | None = None
    # the paper's protocol is one simulation; the all-wheel scenarios share another
    braking = [n for n in scenarios if n != TRACTION_SCENARIO]
    groups = [[n for n in braking if n == 'paper'], [n for n in braking if n != 'paper']]
    if TRACTION_SCENARIO in scenarios:
        document['scenarios'][TRACTION_SCENARIO] = traction_scenario(
            campaign, config, test_seeds, calibration_seed, methods, jobs=jobs, quiet=quiet)
    for group in [g for g in groups if g]:
        setups = {name: scenario_setup(name, campaign, config) for name in group}
        shared = setups[group[0]][0]
        if group[0] != 'paper':
            # one simulation with every aid; each scenario takes what it has
            shared = dataclasses.replace(shared, sensors=dataclasses.replace(
                shared.sensors, reference_rate_hz=REFERENCE_RATE_HZ, brake_torque=True))
        calibration_seeds = draws if group[0] == 'paper' else draws[:1]
        pools = unlabelled_pools(calibration_seeds, unlabelled_campaigns, test_seeds, methods)
        events = run_events(shared, {n: setups[n][1] for n in group},
                            seeds_to_run(calibration_seeds, pools, test_seeds), jobs=jobs,
                            label=f"accuracy {', '.join(group)}", quiet=quiet)
        for name in group:
            scenario_campaign, scenario_config = setups[name]
            by_seed = events[name]
            calibrations, unlabelled = split_calibrations(by_seed, calibration_seeds, pools)
            calibration = calibrations[calibration_seed]
            if name == 'paper':
                paper_calibration = calibration
            document['scenarios'][name] = {
                'braked': list(scenario_config.wheels.braked),
                'reference': 'wheels' if scenario_config.wheels.reference else (
                    'none' if scenario_campaign.sensors.reference_rate_hz == 0 else
                    f'{scenario_campaign.sensors.reference_rate_hz:g} Hz, '
                    f'{scenario_campaign.sensors.reference_noise_mps:g} m/s'),
                'brake_torque': scenario_campaign.sensors.brake_torque,
                'results': evaluate_scenario(calibration, by_seed, scenario_config, methods,
                                             unlabelled=unlabelled.get(calibration_seed)),
            }
            if len(calibrations) > 1:
                document['scenarios'][name]['calibration_draws'] = draw_summary(
                    calibrations, by_seed, scenario_config, methods,
                    document['scenarios'][name]['results'], unlabelled)
    document['scenarios'] = {n: document['scenarios'][n] for n in scenarios}
    if vehicles:
        document['vehicles'] = vehicle_accuracy(
            vehicles, config, seeds=len(test_seeds), methods=methods,
            calibration_seed=calibration_seed, jobs=jobs, quiet=quiet,
            calibration_draws=calibration_draws, unlabelled_campaigns=unlabelled_campaigns)
    document['table'] = table_rows(document)
    document['traction_table'] = traction_table_rows(document)
    if drives is not None:
        if paper_calibration is None:
            paper_calibration = run_events(
                campaign, {'paper': config}, [calibration_seed], jobs=jobs,
                label='accuracy drives: calibration', quiet=quiet)['paper'][calibration_seed]
        seeds_ = (list(drive_seeds) if drive_seeds is not None
                  else [drives.seed + i for i in range(5)])
        document[DRIVES] = surface_change_drives(
            drives, drive_config(paper_calibration, config), seeds_, jobs=jobs, quiet=quiet)
    return document


def drive_config(calibration: Sequence[WheelEvent], config: EstimatorConfig,
                 mu_cut: float = 0.4) -> EstimatorConfig:
    """``config`` with the classes calibrated on labelled ``calibration`` events at ``mu_cut``.

    The classes' likelihoods weigh the brakings in the road belief; each
    braking's own decision keeps ``config``'s method.
    """
    params = calibrated('likelihood', calibration, config, mu_cut).params
    return config.replace(classifier=dataclasses.replace(
        params, method=config.classifier.method, change_hazard=config.classifier.change_hazard))


def fixed_defaults(
    tests: dict[int, list[WheelEvent]], config: EstimatorConfig, methods: Sequence[str],
) -> dict[str, Any]:
    """Each labelled method with the shipped classifier parameters, uncalibrated, at their mu_cut.

    The defaults come from the paper vehicle; on another vehicle this is what
    a user gets who skips `tirefriction calibrate`.
    """
    out: dict[str, Any] = {}
    pooled_events = [e for seed in tests for e in tests[seed]]
    for method in [m for m in methods if m != 'unlabelled']:
        classifier = make_classifier(dataclasses.replace(config.classifier, method=method))
        result = score(classifier, pooled_events, config)
        result['error_mean_over_seeds'] = _mean([score(classifier, tests[s], config)['error']
                                                 for s in tests])
        out[method] = result
    return out


def vehicle_accuracy(
    campaigns: Mapping[str, Campaign], config: EstimatorConfig, *, seeds: int = 5,
    methods: Sequence[str] = METHODS, calibration_seed: int = CALIBRATION_SEED,
    jobs: int | None = None, quiet: bool = False, calibration_draws: int = 1,
    unlabelled_campaigns: int = UNLABELLED_CAMPAIGNS,
) -> dict[str, Any]:
    """Every method on further vehicles, under the paper's protocol; their part of the JSON.

    Parameters
    ----------
    campaigns : mapping of str to Campaign
        Each vehicle's campaign: its vehicle parameters, tyre model, wheels
        and surfaces. The estimator is given the vehicle's parameters, as a
        fleet would know them.
    config : EstimatorConfig
        The estimator configuration; its vehicle and wheels are replaced by
        each campaign's.
    seeds : int, optional
        Test campaigns per vehicle: its seed and the ``seeds - 1`` after it.
        Default 5.
    methods : sequence of str, optional
        Default all of them.
    calibration_seed : int, optional
        Seed of the labelled calibration campaign; ``unlabelled`` sees it
        without its labels. Default 1.
    jobs : int, optional
        Processes; default one per core.
    quiet : bool, optional
        Draw no progress bar.
    calibration_draws : int, optional
        As `accuracy`'s. Default 1.
    unlabelled_campaigns : int, optional
        As `accuracy`'s. Default `UNLABELLED_CAMPAIGNS`.

    Returns
    -------
    dict
        Per vehicle: its tyre model and mass, ``results`` as `evaluate_scenario`
        gives them, ``fixed_defaults``, the shipped parameters uncalibrated, and
        with more than one draw ``calibration_draws`` (`draw_summary`).
    """
    out: dict[str, Any] = {}
    for name, campaign in campaigns.items():
        vehicle_config = dataclasses.replace(config, vehicle=campaign.vehicle,
                                             wheels=campaign.wheels)
        test_seeds = [campaign.seed + i for i in range(seeds)]
        draws = draw_seeds(calibration_seed, calibration_draws, test_seeds)
        pools = unlabelled_pools(draws, unlabelled_campaigns, test_seeds, methods)
        by_seed = run_events(campaign, {'paper': vehicle_config},
                             seeds_to_run(draws, pools, test_seeds),
                             jobs=jobs, label=f'accuracy {name}', quiet=quiet)['paper']
        calibrations, unlabelled = split_calibrations(by_seed, draws, pools)
        calibration = calibrations[calibration_seed]
        out[name] = {
            'tire_model': campaign.tire_model,
            'mass_kg': campaign.vehicle.mass_kg,
            'stiffness': {s.name: list(s.stiffness) for s in campaign.surfaces},
            'seeds': test_seeds,
            'results': evaluate_scenario(calibration, by_seed, vehicle_config, methods,
                                         unlabelled=unlabelled.get(calibration_seed)),
            'fixed_defaults': fixed_defaults(by_seed, vehicle_config, methods),
        }
        if len(draws) > 1:
            out[name]['calibration_draws'] = draw_summary(
                calibrations, by_seed, vehicle_config, methods, out[name]['results'], unlabelled)
    return out


def draw_seeds(calibration_seed: int, draws: int, test_seeds: Sequence[int],
               what: str = 'calibration draws') -> list[int]:
    """The seeds of ``draws`` calibration campaigns from ``calibration_seed`` on.

    Raises
    ------
    ConfigError
        If ``draws`` is below 1 (the message names ``what``), or a draw's
        seed is one of ``test_seeds``.

    Examples
    --------
    >>> draw_seeds(1, 3, [2003, 2004])
    [1, 2, 3]
    """
    if draws < 1:
        msg = f'{what} must be at least 1, got {draws}'
        raise ConfigError(msg)
    seeds = [calibration_seed + i for i in range(draws)]
    for seed in seeds:
        check_calibration_seed(seed, test_seeds)
    return seeds


def draw_summary(
    calibrations: Mapping[int, Sequence[WheelEvent]], tests: dict[int, list[WheelEvent]],
    config: EstimatorConfig, methods: Sequence[str], record: dict[str, Any],
    unlabelled: Mapping[int, Sequence[WheelEvent]] | None = None,
) -> dict[str, Any]:
    """Every method calibrated on each labelled draw, scored on the same ``tests``.

    One draw of 28 calibration brakings moves a method's error by several
    points, and a ratio of two methods' errors more: the mean over draws is
    the steadier figure. The first draw is the run of record's, whose
    `evaluate_scenario` results ``record`` already holds every table demand.
    ``unlabelled`` gives each draw's unlabelled pool (`split_calibrations`);
    default the draw itself.

    Returns
    -------
    dict
        ``seeds``, the draws' seeds, and per method and table demand (as in
        ``results``): ``error_mean`` and ``undecided_mean``, each draw's
        error (`evaluate_scenario`'s mean over the test seeds) and undecided
        share averaged over the draws that calibrated, ``error_by_draw``
        (None where a draw did not calibrate) and ``draws`` (those that did).
    """
    first, *others = calibrations
    pools = unlabelled or {}
    by_draw = {first: record, **{seed: evaluate_scenario(calibrations[seed], tests, config,
                                                         methods, TABLE_MU_CUTS, pools.get(seed))
                                 for seed in others}}
    out: dict[str, Any] = {'seeds': list(calibrations)}
    for method in methods:
        out[method] = {}
        for mu_cut in TABLE_MU_CUTS:
            key = f'{mu_cut:g}'
            cells = [by_draw[seed][method][key] for seed in calibrations]
            errors = [c.get('error_mean_over_seeds') for c in cells]
            done = [c for c in cells if 'error_mean_over_seeds' in c]
            out[method][key] = {
                'error_mean': _mean([c['error_mean_over_seeds'] for c in done]),
                'undecided_mean': _mean([c['undecided'] for c in done]),
                'error_by_draw': errors,
                'draws': len(done),
            }
    return out


def _sections(document: dict[str, Any]) -> dict[str, Any]:
    """The scenarios of the paper vehicle, then the further vehicles, by display name."""
    sections = dict(document['scenarios'])
    for name, vehicle in document.get('vehicles', {}).items():
        sections[f"{name} ({vehicle['tire_model']})"] = vehicle
    return sections


def table_rows(document: dict[str, Any]) -> list[dict[str, str]]:
    """One row per scenario or vehicle and method: error, undecided and Brier at each mu_cut."""
    rows = []
    for name, scenario in _sections(document).items():
        if scenario.get('kind') == 'traction':
            continue
        for method, by_demand in scenario['results'].items():
            row = {'scenario': name, 'method': method}
            for mu_cut in TABLE_MU_CUTS:
                r = by_demand.get(f'{mu_cut:g}', {})
                if 'error' not in r:
                    row[f'{mu_cut:g}'] = 'not calibrated'
                    continue
                brier = r['brier']
                row[f'{mu_cut:g}'] = (
                    f"{_pct(r['error'])} wrong, {_pct(r['undecided'])} undecided, Brier "
                    + (f'{brier:.3f}' if brier is not None and math.isfinite(brier) else '-')
                )
            rows.append(row)
    return rows


def drive_summary(document: dict[str, Any]) -> str:
    """The surface-change drives in two lines; '' when the document has none."""
    d = document.get(DRIVES)
    if not d:
        return ''
    delay = d['mean_delay']
    known = d.get('known_change_accuracy')
    reference = (f'; told where the road changes: {_pct(known)}'
                 if known is not None else '')
    if delay is not None and math.isfinite(delay):
        detect = f'a change takes {delay:.2f} brakings to detect on average'
        detect += (f", at most {d['max_delay']}" if d['max_delay'] is not None
                   else f", {d['missed']} changes missed")
    else:
        detect = 'no change detected'
    return (
        f"surface-change drives (seeds {', '.join(map(str, d['seeds']))}, "
        f"{d['stretch_brakings']} brakings per stretch, hazard {d['change_hazard']:g}): "
        f"fused_surface right on {_pct(d['fused_accuracy'])} of the {d['settled']} brakings "
        f"not among the first {d['settle_brakings']} after a change "
        f"(each braking alone: {_pct(d['single_accuracy'])}{reference});\n{detect}."
    )


def drive_brakings(document: dict[str, Any]) -> list[str]:
    """Each surface-change drive braking by braking, one line per belief; [] without drives.

    Each braking is the first letter of a class (``-`` for none), stretches
    apart: the truth, the braking's own decision, the fused belief, and the
    belief told where the road changes (`known_change_surfaces`). A letter
    in lower case is wrong.

    Examples
    --------
    >>> rows = [{'truth': t, 'surface': None, 'fused_surface': f, 'known_change_surface': t,
    ...          'first_of_stretch': i in (0, 2)}
    ...         for i, (t, f) in enumerate(zip('ddss', 'ddds'))]
    >>> for line in drive_brakings({DRIVES: {'by_seed': {'7': {'brakings': rows}}}}):
    ...     print(line)
    7 truth DD SS
      alone -- --
      fused DD dS
      told  DD SS
    """
    lines: list[str] = []
    for seed, drive in document.get(DRIVES, {}).get('by_seed', {}).items():
        rows = drive.get('brakings', [])
        for name, key in (('truth', 'truth'), ('alone', 'surface'), ('fused', 'fused_surface'),
                          ('told', 'known_change_surface')):
            text = ''
            for row in rows:
                if row['first_of_stretch'] and text:
                    text += ' '
                value = row[key]
                letter = value[0].upper() if value else '-'
                text += letter if value is None or value == row['truth'] else letter.lower()
            lines.append(f"{seed if name == 'truth' else '':{len(seed)}} {name:5} {text}".rstrip())
    return lines


def traction_setup(
    campaign: Campaign, config: EstimatorConfig
) -> tuple[Campaign, EstimatorConfig]:
    """The campaign and the configuration of the traction scenario.

    The paper's vehicle and roads, driven through the front axle: ordinary
    acceleration (`TRACTION_DEMAND`, `TRACTION_RAMP_S`), no brake applied.
    The rear wheels roll freely and are the reference of the front wheels'
    slip (Gustafsson's driven against non-driven wheels); the acceleration of
    Eq. (10) comes from the IMU (``observer.use_imu``).
    """
    vehicle = dataclasses.replace(campaign.vehicle, driven_axle='front')
    names = campaign.wheels.names
    wheels = WheelParams(names=names, braked=(names[0],), reference=names[2:])
    fwd = dataclasses.replace(campaign, vehicle=vehicle, wheels=wheels, manoeuvre='traction',
                              demand=TRACTION_DEMAND, ramp_s=TRACTION_RAMP_S)
    # the acceleration from the IMU: differentiated wheel speeds are noisy by about
    # 0.3 m/s^2, a friction noise of 0.06 on a front wheel, as large as the demand itself
    observer = dataclasses.replace(config.observer, use_imu=True)
    return fwd, dataclasses.replace(config, vehicle=vehicle, wheels=wheels, observer=observer)


def traction_scenario(
    campaign: Campaign, config: EstimatorConfig, test_seeds: Sequence[int],
    calibration_seed: int, methods: Sequence[str], *, jobs: int | None = None,
    quiet: bool = False,
) -> dict[str, Any]:
    """Simulate and score the traction scenario: one entry of the document's scenarios.

    Each driven wheel's main traction event counts, calibrated on the
    calibration seed and scored on the test seeds at `TRACTION_MU_CUTS`.
    """
    fwd, fwd_config = traction_setup(campaign, config)
    events = run_events(fwd, {TRACTION_SCENARIO: fwd_config}, [calibration_seed, *test_seeds],
                        jobs=jobs, label=f'accuracy {TRACTION_SCENARIO}', quiet=quiet)
    by_seed = events[TRACTION_SCENARIO]
    calibration = by_seed.pop(calibration_seed)
    return {
        'kind': 'traction',
        'driven_axle': fwd.vehicle.driven_axle,
        'driven': list(fwd_config.driven_wheels),
        'reference': 'wheels',
        'demand': list(TRACTION_DEMAND),
        'mu_cuts': list(TRACTION_MU_CUTS),
        'brake_torque': False,
        'results': evaluate_scenario(calibration, by_seed, fwd_config, methods,
                                     TRACTION_MU_CUTS),
    }


def traction_table_rows(document: dict[str, Any]) -> list[dict[str, str]]:
    """The traction scenario's rows at its own mu_cuts, beside the paper protocol at 0.4."""
    traction = document['scenarios'].get(TRACTION_SCENARIO)
    if traction is None:
        return []
    braking = document['scenarios'].get('paper')
    rows = []
    for method, by_demand in traction['results'].items():
        row = {'scenario': TRACTION_SCENARIO, 'method': method}
        for mu_cut in TRACTION_MU_CUTS:
            row[f'{mu_cut:g}'] = _cell(by_demand.get(f'{mu_cut:g}', {}))
        if braking is not None and method in braking['results']:
            row['braking (paper) at 0.4'] = _cell(braking['results'][method].get('0.4', {}))
        rows.append(row)
    return rows


def draw_table_rows(document: dict[str, Any]) -> list[dict[str, str]]:
    """One row per section with calibration draws and method: the means over the draws."""
    rows = []
    for name, section in _sections(document).items():
        draws = section.get('calibration_draws')
        if draws is None:
            continue
        for method in [m for m in draws if m != 'seeds']:
            row = {'scenario': name, 'method': method}
            for mu_cut in TABLE_MU_CUTS:
                r = draws[method][f'{mu_cut:g}']
                row[f'{mu_cut:g}'] = (
                    f"{_pct(r['error_mean'])} wrong, {_pct(r['undecided_mean'])} undecided "
                    f"({r['draws']} of {len(draws['seeds'])} draws)")
            rows.append(row)
    return rows


def draw_caption(document: dict[str, Any]) -> str:
    """What `draw_table_rows` shows, or '' without calibration draws."""
    for section in _sections(document).values():
        if 'calibration_draws' in section:
            seeds = section['calibration_draws']['seeds']
            return (f'mean over {len(seeds)} labelled calibration draws (seeds {seeds[0]} to '
                    f"{seeds[-1]}), each scored on the same test seeds:")
    return ''


def _cell(r: dict[str, Any]) -> str:
    if 'error' not in r:
        return 'not calibrated'
    return f"{_pct(r['error'])} wrong, {_pct(r['undecided'])} undecided"


def _pct(value: float | None) -> str:
    return f'{100 * value:.1f}%' if value is not None and math.isfinite(value) else '-'


def format_table(rows: Sequence[dict[str, str]]) -> str:
    """Render the rows as a fixed-width text table."""
    if not rows:
        return ''
    keys = list(rows[0])
    widths = [max(len(k), *(len(r[k]) for r in rows)) for k in keys]
    lines = ['  '.join(k.ljust(w) for k, w in zip(keys, widths, strict=True)),
             '  '.join('-' * w for w in widths)]
    lines += ['  '.join(r[k].ljust(w) for k, w in zip(keys, widths, strict=True)) for r in rows]
    return '\n'.join(lines)


def write_accuracy_report(document: dict[str, Any], out: Path) -> list[Path]:
    """Plot the error against friction demand, per scenario and method."""
    import matplotlib as mpl

    mpl.use('Agg')
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    sections = _sections(document)
    columns = min(len(sections), 3) or 1
    rows = -(-len(sections) // columns) or 1
    fig, axes = plt.subplots(rows, columns, figsize=(4.2 * columns, 3.4 * rows), squeeze=False,
                             sharey=True)
    styles = {'paper': '--', 'likelihood': '-.', 'shape': '-', 'unlabelled': ':'}
    for ax, (name, section) in zip(axes.flat, sections.items(), strict=False):
        for method, by_demand in section['results'].items():
            # traction is scored at its own demands
            demands = [d for d in section.get('mu_cuts', DEMANDS)
                       if by_demand.get(f'{d:g}', {}).get('error') is not None]
            errors = [100 * by_demand[f'{d:g}']['error'] for d in demands]
            ax.plot(demands, errors, styles.get(method, ':'), marker='o', ms=3, label=method)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel('friction demand mu_cut')
        ax.grid(alpha=0.3)
    for ax in axes[:, 0]:
        ax.set_ylabel('misclassified among decided, %')
    for ax in list(axes.flat)[len(sections):]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=7)
    fig.suptitle('Error against friction demand, per method')
    fig.tight_layout()
    path = out / 'error_vs_demand.png'
    fig.savefig(path, dpi=110)
    plt.close(fig)
    table = out / 'accuracy.txt'
    text = format_table(document['table']) + '\n'
    if document.get('traction_table'):
        text += '\n' + format_table(document['traction_table']) + '\n'
    if caption := draw_caption(document):
        text += f'\n{caption}\n' + format_table(draw_table_rows(document)) + '\n'
    summary = drive_summary(document)
    if summary:
        text += f'\n{summary}\n\n' + '\n'.join(drive_brakings(document)) + '\n'
    table.write_text(text)
    return [path, table]


def _simulate(args: tuple[Campaign, EventSpec]) -> SimulatedEvent:
    campaign, spec = args
    return simulate_event(campaign, spec)


def drive_campaign(campaign: Campaign, seed: int,
                   stretch: int = STRETCH_BRAKINGS) -> Campaign:
    """The surface-change campaign at ``seed``, with ``stretch`` brakings per stretch of road."""
    surfaces = tuple(dataclasses.replace(s, count=stretch) for s in campaign.surfaces)
    return dataclasses.replace(campaign, seed=seed, surfaces=surfaces)


def known_change_surfaces(
    evidence: Sequence[Sequence[float]], first_of_stretch: Sequence[bool],
    surfaces: Sequence[str],
) -> list[str | None]:
    r"""The surface a belief would name that knew where the road changes: the reference.

    It fuses the same evidence as `tirefriction_ros.core.belief.RoadBelief`,
    but from equal priors at the first braking of each stretch, and without
    a hazard inside it: :math:`b_c \propto \prod_{i \in \text{stretch}} p(k_i \mid c)`.
    No filter that must find the changes itself does better on average,
    so it bounds what fusing these brakings can reach.

    Parameters
    ----------
    evidence : sequence of sequence of float
        Each braking's class likelihoods (`EventEstimate.evidence`); empty
        when it gave none.
    first_of_stretch : sequence of bool
        Whether each braking is the first on a new stretch of road.
    surfaces : sequence of str
        The classes.

    Returns
    -------
    list of str or None
        After each braking, the most probable class; None while the stretch
        has given no evidence.

    Examples
    --------
    >>> known_change_surfaces([[0.2, 0.8], [0.6, 0.4], [], [0.9, 0.1]],
    ...                       [True, False, True, False], ('soapy', 'dry'))
    ['dry', 'dry', None, 'soapy']
    """
    out: list[str | None] = []
    log_b = np.zeros(len(surfaces))
    seen = False
    for likelihood, first in zip(evidence, first_of_stretch, strict=True):
        if first:
            log_b, seen = np.zeros(len(surfaces)), False
        if len(likelihood) == len(surfaces):
            log_b = log_b + np.log(np.maximum(np.asarray(likelihood, dtype=np.float64), 1e-300))
            seen = True
        out.append(surfaces[int(np.argmax(log_b))] if seen else None)
    return out


def score_drive(
    estimates: Sequence[EventEstimate], labels: Sequence[dict[str, Any]],
    params: ClassifierParams, settle: int = SETTLE_BRAKINGS,
) -> dict[str, Any]:
    """Score the fused belief of one drive, braking by braking.

    Each braking's estimate is the event of the braked wheel that overlaps
    its labelled span the most (None if none does). A braking counts as
    settled unless it is among the first ``settle`` of a stretch of road
    (the drive's first stretch included: the belief starts from nothing).
    The detection delay of a change is the number of brakings on the new
    road up to and including the first whose ``fused_surface`` is the new
    class; None if none of the stretch was.

    Returns
    -------
    dict
        ``brakings``: per braking ``truth``, ``fused_surface``,
        ``fused_probability``, ``surface`` (its own decision, None when
        undecided) and its ``confidence``, ``evidence`` (the probability its
        own likelihoods give the true class, equal priors; None when it gave
        the belief nothing), ``since_change`` (0 for the first braking of a
        stretch), ``settled`` and ``known_change_surface``
        (`known_change_surfaces`); ``settled``, ``settled_right``,
        ``single_right`` and ``known_change_right``, counts; ``delays``, one
        per change.
    """
    rows = []
    evidence: list[tuple[float, ...]] = []
    stretch_index = 0
    for i, label in enumerate(labels):
        if i > 0 and label['surface'] != labels[i - 1]['surface']:
            stretch_index = 0
        truth_index = _truth_index(float(label['mu_max']), params)
        overlap = [(min(e.t_end, label['t_end']) - max(e.t_start, label['t_start']), e)
                   for e in estimates]
        best = max(overlap, key=lambda o: o[0], default=(0.0, None))
        estimate = best[1] if best[0] > 0 else None
        told = estimate.evidence if estimate else ()
        evidence.append(told)
        rows.append({
            'truth': params.surfaces[truth_index],
            'fused_surface': estimate.fused_surface if estimate else None,
            'fused_probability': estimate.fused_probability if estimate else 0.0,
            'surface': estimate.decision.surface if estimate else None,
            'confidence': float(estimate.decision.confidence) if estimate else 0.0,
            'evidence': float(told[truth_index]) if len(told) == len(params.surfaces) else None,
            'since_change': stretch_index,
            'settled': stretch_index >= settle,
            'first_of_stretch': stretch_index == 0,
        })
        stretch_index += 1
    known = known_change_surfaces(evidence, [r['first_of_stretch'] for r in rows],
                                  params.surfaces)
    for row, surface in zip(rows, known, strict=True):
        row['known_change_surface'] = surface
    delays: list[int | None] = []
    for i, row in enumerate(rows):
        if i == 0 or not row['first_of_stretch']:
            continue
        delay = None
        for j in range(i, len(rows)):
            if j > i and rows[j]['first_of_stretch']:
                break
            if rows[j]['fused_surface'] == row['truth']:
                delay = j - i + 1
                break
        delays.append(delay)
    settled = [r for r in rows if r['settled']]
    return {
        'brakings': rows,
        'settled': len(settled),
        'settled_right': sum(r['fused_surface'] == r['truth'] for r in settled),
        'single_right': sum(r['surface'] == r['truth'] for r in settled),
        'known_change_right': sum(r['known_change_surface'] == r['truth'] for r in settled),
        'delays': delays,
    }


def simulate_drives(
    campaign: Campaign, seeds: Sequence[int], *, stretch: int = STRETCH_BRAKINGS,
    jobs: int | None = None, quiet: bool = False,
) -> list[list[SimulatedEvent]]:
    """Each seed's surface-change brakings (`drive_campaign`), in driving order."""
    drives = [drive_campaign(campaign, seed, stretch) for seed in seeds]
    tasks = [(d, spec) for d in drives for spec in d.events()]
    bar = None if quiet else Progress('accuracy surface-change drives', len(tasks))
    simulated: list[SimulatedEvent] = []
    workers = min(jobs or os.cpu_count() or 1, len(tasks))
    with ProcessPoolExecutor(workers) if workers > 1 else _Serial() as pool:
        for event in pool.map(_simulate, tasks):
            simulated.append(event)
            if bar is not None:
                bar.advance(event.spec.name)
    out, start = [], 0
    for d in drives:
        n = sum(s.count for s in d.surfaces)
        out.append(simulated[start:start + n])
        start += n
    return out


class _Serial:
    """`ProcessPoolExecutor`'s ``map`` in this process."""

    def __enter__(self) -> _Serial:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    @staticmethod
    def map(fn: Any, tasks: Sequence[Any]) -> Any:
        return map(fn, tasks)


def score_drives(
    drives: Sequence[Sequence[SimulatedEvent]], seeds: Sequence[int], config: EstimatorConfig,
    *, gap_s: float = DRIVE_GAP_S,
) -> dict[str, Any]:
    """Join each seed's brakings into one drive ``gap_s`` apart, estimate it, score it.

    Returns
    -------
    dict
        ``seeds``; ``by_seed``, each drive's `score_drive`, with each
        braking's ``fused`` surface beside its rows; ``settled``, the
        brakings not among the first ``SETTLE_BRAKINGS`` of a stretch;
        ``fused_accuracy`` of their ``fused_surface``, pooled;
        ``single_accuracy``, their own decisions; ``known_change_accuracy``,
        a belief told where the road changes (`known_change_surfaces`), the
        reference for the fused one; ``delays``, every change's detection
        delay in brakings;
        ``mean_delay``, ``max_delay`` (None when a change was never
        detected) and ``missed`` changes.
    """
    by_seed: dict[str, Any] = {}
    settled = right = single = known = 0
    delays: list[int | None] = []
    for events, seed in zip(drives, seeds, strict=True):
        drive = join_events(events, gap_s)
        estimates, _ = estimate_recording(drive.recording, config)
        result = score_drive(estimates, drive.labels, config.classifier)
        by_seed[str(seed)] = {
            **result, 'fused': [r['fused_surface'] for r in result['brakings']]}
        settled += result['settled']
        right += result['settled_right']
        single += result['single_right']
        known += result['known_change_right']
        delays.extend(result['delays'])
    found = [d for d in delays if d is not None]
    return {
        'seeds': list(seeds),
        'gap_s': gap_s,
        'settle_brakings': SETTLE_BRAKINGS,
        'change_hazard': config.classifier.change_hazard,
        'settled': settled,
        'fused_accuracy': right / settled if settled else math.nan,
        'single_accuracy': single / settled if settled else math.nan,
        'known_change_accuracy': known / settled if settled else math.nan,
        'delays': delays,
        'mean_delay': float(np.mean(found)) if found else math.nan,
        'max_delay': max(found) if found and len(found) == len(delays) else None,
        'missed': len(delays) - len(found),
        'by_seed': by_seed,
    }


def surface_change_drives(
    campaign: Campaign, config: EstimatorConfig, seeds: Sequence[int], *,
    stretch: int = STRETCH_BRAKINGS, gap_s: float = DRIVE_GAP_S,
    jobs: int | None = None, quiet: bool = False,
) -> dict[str, Any]:
    """The fused road belief on surface-change drives, one drive per seed.

    Each seed's campaign (``campaign``, dry -> soapy -> dry, ``stretch``
    brakings per stretch) is simulated (`simulate_drives`), joined into one
    drive ``gap_s`` apart (`tirefriction_ros.sim.drive.join_events`) and
    estimated as one recording with ``config``, whose classifier gives the
    belief its class likelihoods (`score_drives`, `score_drive`).
    """
    drives = simulate_drives(campaign, seeds, stretch=stretch, jobs=jobs, quiet=quiet)
    return {'stretch_brakings': stretch,
            **score_drives(drives, seeds, config, gap_s=gap_s)}
