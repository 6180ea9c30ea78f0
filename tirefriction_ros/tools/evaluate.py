"""`tirefriction evaluate`: the estimator over recorded bags, as JSON and a table."""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import os
import shutil
import threading
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tirefriction_ros.bagio import (
    BagFormatError,
    RoadEstimateRecord,
    read_recording,
    resolve_bag,
    write_estimates,
)
from tirefriction_ros.core.baseline import BaselineStateError
from tirefriction_ros.core.errors import ConfigError, TireFrictionError
from tirefriction_ros.core.pipeline import estimate_recording
from tirefriction_ros.core.radius import reference_radius
from tirefriction_ros.core.tonering import RingMemory, RingStateError
from tirefriction_ros.tools.progress import Progress

if TYPE_CHECKING:
    from collections.abc import Callable, Iterator, Mapping, Sequence

    from tirefriction_ros.core.estimator import EventEstimate
    from tirefriction_ros.core.params import ClassifierParams, EstimatorConfig


#: Seconds to wait for a Dask scheduler to answer.
DASK_CONNECT_TIMEOUT_S = 30.0


@dataclass(frozen=True)
class BagResult:
    """The estimates of one bag and the true mu_max of each, where known.

    ``rolling_radius_m``: the rolling radius its IMU shows
    (`tirefriction_ros.core.radius.reference_radius`), NaN where it cannot tell.
    """

    bag: str
    path: Path
    estimates: list[EventEstimate]
    truths: list[float | None]
    rolling_radius_m: float = math.nan

    @property
    def has_truth(self) -> bool:
        """Whether any event's truth is known."""
        return any(t is not None for t in self.truths)

    def labelled(self) -> Iterator[tuple[EventEstimate, float | None]]:
        """Each estimate with its truth."""
        return zip(self.estimates, self.truths, strict=True)


@dataclass(frozen=True)
class BagFailure:
    """A bag that could not be evaluated, and why: a value, so a fleet loop can collect it.

    Attributes
    ----------
    bag : str
        The bag's name (see `bag_name`).
    path : Path
        The bag as given.
    reason : str
        Why it was skipped, one line.
    """

    bag: str
    path: Path
    reason: str

    def line(self) -> str:
        """The one line reported on stderr: ``bad bag PATH: reason``."""
        return f'bad bag {self.path}: {self.reason}'

    def to_record(self) -> dict[str, str]:
        """The JSON record of the `evaluate` summary's ``bad_bags``."""
        return {'bag': self.bag, 'path': str(self.path), 'reason': self.reason}


@dataclass(frozen=True)
class FleetEvaluation:
    """The outcome of many bags: the good ones' results and the bad ones' failures."""

    results: list[BagResult]
    failures: list[BagFailure]


def bag_name(path: Path) -> str:
    """The name a bag goes by in results: its directory name, or the file's stem."""
    return path.stem if path.suffix == '.mcap' else path.name


def _reason(path: Path, err: Exception) -> str:
    """``err`` as a reason, without the ``bag 'PATH' is`` that the bad-bag line already says."""
    text = str(err) if isinstance(err, TireFrictionError) else f'{type(err).__name__}: {err}'
    for prefix in (f'bag {str(path)!r} is ', f'bag {str(path)!r} '):
        if text.startswith(prefix):
            return text[len(prefix):]
    return text


def evaluate_bag(
    path: Path,
    config: EstimatorConfig,
    *,
    labels: Mapping[str, Mapping[str, Any]] | None = None,
    wheel_topic: str | None = None,
    imu_topic: str | None = None,
    ring_memory: RingMemory | None = None,
) -> BagResult | BagFailure:
    """Run the estimator on one bag; a bad bag is a `BagFailure`, not an exception.

    This is the unit of work that `evaluate_fleet` maps over bags; it takes
    and returns only picklable values, so it can run in worker processes.

    Parameters
    ----------
    path : Path
        A rosbag2 directory or ``.mcap`` file.
    config : EstimatorConfig
        Estimator configuration.
    labels : mapping, optional
        ``{bag name: label}`` whose ``mu_max`` is the truth for bags that do
        not carry ``/vehicle/truth/mu_max``. None by default.
    wheel_topic, imu_topic : str, optional
        The wheel-speed and IMU topics; None by default: found by type in
        the bag (see `tirefriction_ros.bagio.resolve_topics`).
    ring_memory : RingMemory, optional
        With ``observer.tone_ring_correction``: the vehicle's tone rings as
        learnt from its earlier bags, updated in place with this one's.

    Returns
    -------
    BagResult or BagFailure
        The estimates, or why the bag could not be read or estimated.
    """
    path = Path(path)
    name = bag_name(path)
    try:
        recording = read_recording(resolve_bag(path), config.wheels.names,
                                   wheel_topic=wheel_topic, imu_topic=imu_topic)
        estimates, _ = estimate_recording(recording, config, ring_memory=ring_memory)
        radius = reference_radius(recording, config)
    except ConfigError:
        raise  # the configuration is shared by every bag: not this bag's fault
    except Exception as err:  # any damage of one bag is that bag's failure alone
        return BagFailure(name, path, _reason(path, err))
    label = labels.get(name) if labels is not None else None
    if label is not None:
        # imported here: the simulator's modules (scipy.signal) cost seconds of start-up
        from tirefriction_ros.tools.simulate import label_truth
    truths = [
        # the truth in force when the event ended; a label covers a whole bag
        recording.truth_at(e.t_end_ns) if recording.truth_mu_max is not None
        else (label_truth(label, e.t_end) if label is not None else None)
        for e in estimates
    ]
    return BagResult(name, path, estimates, truths, radius)


def default_workers() -> int:
    """Processes of ``evaluate --workers`` by default: every core this process may use."""
    if hasattr(os, 'sched_getaffinity'):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


def _outcomes_serial(paths: Sequence[Path], work: Callable[[Path], BagResult | BagFailure]
                     ) -> Iterator[BagResult | BagFailure]:
    for path in paths:
        yield work(path)


@contextlib.contextmanager
def _outcomes_pool(paths: Sequence[Path], work: Callable[[Path], BagResult | BagFailure],
                   workers: int) -> Iterator[Iterator[BagResult | BagFailure]]:
    """Outcomes from a pool of worker processes, in the order of ``paths``.

    Forked where the platform can and this process runs no other thread (the
    workers inherit the imported modules, so none pays the start-up again); a
    process with threads (whose locks a fork would copy held) uses a fork
    server that has imported this module once; spawned elsewhere.
    """
    methods = multiprocessing.get_all_start_methods()
    if 'fork' in methods and threading.active_count() == 1:
        context = multiprocessing.get_context('fork')
    elif 'forkserver' in methods:
        context = multiprocessing.get_context('forkserver')
        context.set_forkserver_preload([__name__])
    else:
        context = multiprocessing.get_context('spawn')
    with ProcessPoolExecutor(workers, mp_context=context) as pool:
        futures = [pool.submit(work, path) for path in paths]
        try:
            yield (future.result() for future in futures)
        finally:
            for future in futures:
                future.cancel()


@contextlib.contextmanager
def _outcomes_dask(paths: Sequence[Path], work: Callable[[Path], BagResult | BagFailure],
                   address: str) -> Iterator[Iterator[BagResult | BagFailure]]:
    """Outcomes from the workers of a Dask distributed scheduler, in the order of ``paths``."""
    try:
        from distributed import Client
    except ImportError:
        msg = ('--scheduler needs Dask distributed, which is not installed: '
               'pip install -r requirements.txt (dask, distributed)')
        raise ConfigError(msg) from None
    try:
        client = Client(address, timeout=DASK_CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as err:
        msg = f'cannot reach the Dask scheduler {address!r}: {err}'
        raise ConfigError(msg) from None
    with client:
        # pure=False: a bag may change between runs under the same path
        futures = client.map(work, list(paths), pure=False)
        try:
            yield (_dask_result(future, Path(path))
                   for future, path in zip(futures, paths, strict=True))
        finally:
            client.cancel(futures)


def _dask_result(future: Any, path: Path) -> BagResult | BagFailure:
    """A task's outcome, or its failure.

    A task that lost its workers (say, one bag exhausts their memory) is that
    bag's failure, as on one machine a damaged bag is.
    """
    try:
        outcome: BagResult | BagFailure = future.result()
    except ConfigError:
        raise
    except Exception as err:  # the workers' trouble with this bag, not the fleet's
        return BagFailure(bag_name(path), path, f'on the cluster: {type(err).__name__}: {err}')
    return outcome


def known_rings(config: EstimatorConfig) -> RingMemory | None:
    """The vehicle's tone rings in ``observer.tone_ring_state_file``, as the node keeps them.

    The file is only read. None without the correction or a file named, and
    while the file does not exist yet (the node writes it once it has learnt).

    Raises
    ------
    ConfigError
        If the file cannot be read, or holds other rings or damaged numbers.
    """
    obs = config.observer
    if not (obs.tone_ring_correction and obs.tone_ring_state_file):
        return None
    try:
        return RingMemory.read(obs.tone_ring_state_file, obs.tone_ring_teeth,
                               len(config.wheels.names))
    except (BaselineStateError, RingStateError) as err:
        msg = f'observer.tone_ring_state_file: {err}'
        raise ConfigError(msg) from None


@dataclass(frozen=True)
class _BagWork:
    """`evaluate_bag` with every argument but the path bound: picklable, for any worker.

    With a ``ring_memory`` the bags are one vehicle's, evaluated in order in
    this process: the memory carries its tone rings from bag to bag. Else
    each bag starts from a copy of ``rings`` (`known_rings`), or afresh.
    """

    config: EstimatorConfig
    labels: Mapping[str, Mapping[str, Any]] | None
    wheel_topic: str | None
    imu_topic: str | None
    ring_memory: RingMemory | None = None
    rings: RingMemory | None = None

    def __call__(self, path: Path) -> BagResult | BagFailure:
        memory = self.ring_memory
        if memory is None and self.rings is not None:
            memory = self.rings.copy()
        return evaluate_bag(Path(path), self.config, labels=self.labels,
                            wheel_topic=self.wheel_topic, imu_topic=self.imu_topic,
                            ring_memory=memory)


def evaluate_fleet(
    paths: Sequence[Path],
    config: EstimatorConfig,
    *,
    labels: Mapping[str, Mapping[str, Any]] | None = None,
    quiet: bool = False,
    strict: bool = False,
    wheel_topic: str | None = None,
    imu_topic: str | None = None,
    workers: int = 1,
    scheduler: str | None = None,
    carry_rings: bool = False,
) -> FleetEvaluation:
    """Run the estimator on each bag, skipping the bad ones.

    Parameters
    ----------
    paths : sequence of Path
        rosbag2 directories or ``.mcap`` files.
    config : EstimatorConfig
        Estimator configuration.
    labels : mapping, optional
        Truth by bag name, as in `evaluate_bag`.
    quiet : bool, optional
        Draw no progress bar; False by default. One bag gets none either.
    strict : bool, optional
        Stop at the first bad bag; False by default: evaluate all the others.
    wheel_topic, imu_topic : str, optional
        The topics of every bag, as in `evaluate_bag`.
    workers : int, optional
        Processes to evaluate the bags on; 1 by default: this process alone.
        More than one bag per worker is needed to use them all.
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://host:8786``) whose
        workers evaluate the bags instead; None by default. The paths must
        name the bags as the workers see them (see docs/FLEET.md).
    carry_rings : bool, optional
        The bags are one vehicle's: with ``observer.tone_ring_correction``, its
        tone rings as learnt from each bag carry to the next, in the order of
        ``paths``, in this process (`tirefriction_ros.core.tonering.RingMemory`,
        as a live node keeps them over a drive). False by default: each bag
        starts afresh, or from the rings of ``observer.tone_ring_state_file``
        where it names a file the slip-estimator node wrote (`known_rings`;
        read, never written), as the carried rings do too.

    Returns
    -------
    FleetEvaluation
        The good bags' results and the bad bags' failures, each in the order
        of ``paths``, whatever runs them.

    Raises
    ------
    ConfigError
        If ``workers`` is below 1, the scheduler cannot be reached or Dask is
        not installed, the configuration does not suit a bag, or
        ``observer.tone_ring_state_file`` cannot be used.
    """
    if workers < 1:
        msg = f'workers must be at least 1, got {workers}'
        raise ConfigError(msg)
    carry = carry_rings and config.observer.tone_ring_correction
    obs = config.observer
    known = known_rings(config)
    memory = None
    if carry:
        memory = known or RingMemory(obs.tone_ring_teeth, len(config.wheels.names))
    work = _BagWork(config, labels, wheel_topic, imu_topic, memory, None if carry else known)
    bar = None if quiet or len(paths) < 2 else Progress('evaluate', len(paths))
    fleet = FleetEvaluation([], [])
    if carry:
        # one bag after the other: each needs what the ones before it taught
        source: contextlib.AbstractContextManager[Iterator[BagResult | BagFailure]] = (
            contextlib.nullcontext(_outcomes_serial(paths, work)))
    elif scheduler is not None:
        source = _outcomes_dask(paths, work, scheduler)
    elif min(workers, len(paths)) > 1:
        source = _outcomes_pool(paths, work, min(workers, len(paths)))
    else:
        source = contextlib.nullcontext(_outcomes_serial(paths, work))
    with source as outcomes:
        for outcome in outcomes:
            if isinstance(outcome, BagFailure):
                fleet.failures.append(outcome)
            else:
                fleet.results.append(outcome)
            if bar is not None:
                bar.advance(outcome.bag if isinstance(outcome, BagResult)
                            else f'{outcome.bag} (bad)')
            if strict and isinstance(outcome, BagFailure):
                break
    return fleet


def evaluate_bags(
    paths: Sequence[Path],
    config: EstimatorConfig,
    *,
    labels: Mapping[str, Mapping[str, Any]] | None = None,
    quiet: bool = False,
    wheel_topic: str | None = None,
    imu_topic: str | None = None,
) -> list[BagResult]:
    """Run the estimator on each bag, all of which must be good.

    Parameters
    ----------
    paths : sequence of Path
        rosbag2 directories or ``.mcap`` files.
    config : EstimatorConfig
        Estimator configuration.
    labels : mapping, optional
        Truth by bag name, as in `evaluate_bag`.
    quiet : bool, optional
        Draw no progress bar.
    wheel_topic, imu_topic : str, optional
        The topics of every bag, as in `evaluate_bag`.

    Raises
    ------
    BagFormatError
        At the first bag that is missing, corrupt or has no wheel speeds.
    """
    fleet = evaluate_fleet(paths, config, labels=labels, quiet=quiet, strict=True,
                           wheel_topic=wheel_topic, imu_topic=imu_topic)
    if fleet.failures:
        raise BagFormatError(fleet.failures[0].line())
    return fleet.results


#: Sub-directory of ``--report DIR`` that holds one estimates bag per evaluated bag.
ESTIMATES_DIR = 'estimates'


def write_estimate_bags(results: Sequence[BagResult], out: Path) -> list[Path]:
    """Write each bag's events as ``tirefriction_ros/msg/RoadEstimate`` messages.

    Each evaluated bag gets a rosbag2 bag ``out/estimates/NAME`` of its own, on
    ``/tirefriction/evaluation/road_estimate``, each event stamped at its end on
    the input bag's clock, so that it plays beside its input. Two input bags
    of one name get ``NAME`` and ``NAME_2``. An estimates bag of an earlier run
    is replaced; a directory there that is not one is left alone.

    Returns
    -------
    list of pathlib.Path
        The bags written, in the order of ``results``.

    Raises
    ------
    BagFormatError
        If ``out/estimates/NAME`` exists and is not an estimates bag.
    """
    folder = out / ESTIMATES_DIR
    folder.mkdir(parents=True, exist_ok=True)
    taken: set[str] = set()
    paths = []
    for result in results:
        name, count = result.bag, 1
        while name in taken:
            count += 1
            name = f'{result.bag}_{count}'
        taken.add(name)
        target = folder / name
        if target.exists() and not (target.is_dir() and {
                p.name for p in target.iterdir()} == {'metadata.yaml', f'{name}.mcap'}):
            msg = f'{str(target)!r} exists and is not an estimates bag; not replacing it'
            raise BagFormatError(msg)
        records = [RoadEstimateRecord.from_estimate(e, truth) for e, truth in result.labelled()]
        # written beside, then moved in: an interrupted run leaves the old bag whole
        staging = folder / '.partial' / name
        shutil.rmtree(staging, ignore_errors=True)
        staging.parent.mkdir(exist_ok=True)
        write_estimates(staging, records)
        if target.exists():
            shutil.rmtree(target)
        staging.rename(target)
        paths.append(target)
    shutil.rmtree(folder / '.partial', ignore_errors=True)
    return paths


def truth_surface(mu_max: float, params: ClassifierParams) -> str:
    """The class whose nominal mu_max is nearest a true mu_max."""
    index = int(np.argmin(np.abs(np.asarray(params.mu_max) - mu_max)))
    return params.surfaces[index]


def event_record(
    result: BagResult, estimate: EventEstimate, truth_mu_max: float | None,
    params: ClassifierParams,
) -> dict[str, Any]:
    """The JSON record of one event: its bag, `EventEstimate.to_record`, and the truth."""
    d = estimate.decision
    record: dict[str, Any] = {'bag': result.bag, **estimate.to_record()}
    if truth_mu_max is not None:
        truth = truth_surface(truth_mu_max, params)
        record['truth_mu_max'] = truth_mu_max
        record['truth_surface'] = truth
        record['correct'] = None if d.surface is None else d.surface == truth
    return record


def evaluation_document(
    results: Sequence[BagResult],
    config: EstimatorConfig,
    failures: Sequence[BagFailure] = (),
) -> dict[str, Any]:
    """The `evaluate --json` document: events, a summary and the parameters used.

    The summary's ``bags`` counts the bags evaluated; ``bad_bags`` lists the
    skipped ones, each with its ``bag``, ``path`` and ``reason``.
    """
    params = config.classifier
    events = [event_record(r, e, t, params) for r in results for e, t in r.labelled()]
    decided = [e for e in events if e['surface'] is not None]
    scored = [e for e in decided if e.get('correct') is not None]
    summary: dict[str, Any] = {
        'bags': len(results),
        'events': len(events),
        'decided': len(decided),
        'bags_without_event': sorted(r.bag for r in results if not r.estimates),
        'bad_bags': [f.to_record() for f in failures],
    }
    if scored:
        right = sum(1 for e in scored if e['correct'])
        summary['scored'] = len(scored)
        summary['correct'] = right
        summary['accuracy'] = right / len(scored)
    if any(e['kind'] != 'braking' for e in events):
        # traction events are decided at their own demand: their figures apart
        summary['by_kind'] = {kind: kind_summary([e for e in events if e['kind'] == kind])
                              for kind in sorted({e['kind'] for e in events})}
    return {'events': events, 'summary': summary, 'parameters': config.to_flat()}


def kind_summary(events: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Events, decided and, with truth, correct and accuracy, of one kind of event."""
    decided = [e for e in events if e['surface'] is not None]
    scored = [e for e in decided if e.get('correct') is not None]
    out: dict[str, Any] = {'events': len(events), 'decided': len(decided)}
    if scored:
        right = sum(1 for e in scored if e['correct'])
        out.update(scored=len(scored), correct=right, accuracy=right / len(scored))
    return out


def format_table(events: Sequence[Mapping[str, Any]]) -> str:
    """Render event records as a fixed-width text table."""
    columns = [
        ('bag', 'bag', '{}'),
        ('wheel', 'wheel', '{}'),
        ('t_start', 't_start', '{:.2f}'),
        ('t_end', 't_end', '{:.2f}'),
        ('mu_cut', 'mu_cut', '{:.3f}'),
        ('k', 'k', '{:.1f}'),
        ('delta', 'delta', '{:+.4f}'),
        ('surface', 'surface', '{}'),
        ('mu_max', 'mu_max', '{:.2f}'),
        ('confidence', 'conf', '{:.2f}'),
        ('truth_mu_max', 'truth', '{:.2f}'),
        ('correct', 'ok', '{}'),
    ]
    if not any('truth_mu_max' in e for e in events):
        columns = columns[:-2]
    if any(e.get('kind', 'braking') != 'braking' for e in events):
        columns.insert(2, ('kind', 'kind', '{}'))
    rows = [[title for _, title, _ in columns]]
    for e in events:
        row = []
        for key, _, fmt in columns:
            value = e.get(key)
            if value is None:
                row.append('-' if key != 'surface' else 'undecided')
            elif isinstance(value, bool):
                row.append('yes' if value else 'NO')
            else:
                row.append(fmt.format(value))
        rows.append(row)
    widths = [max(len(r[i]) for r in rows) for i in range(len(columns))]
    lines = ['  '.join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)) for r in rows]
    lines.insert(1, '  '.join('-' * w for w in widths))
    return '\n'.join(lines)


def format_summary(summary: Mapping[str, Any]) -> str:
    """One line: how many events, decided, and the accuracy when truth is known."""
    text = f"{summary['events']} events in {summary['bags']} bags, {summary['decided']} decided"
    if 'accuracy' in summary:
        text += (
            f"; {summary['correct']}/{summary['scored']} correct "
            f"({100 * summary['accuracy']:.1f}%)"
        )
    for kind, part in summary.get('by_kind', {}).items():
        text += f"; {kind}: {part['decided']}/{part['events']} decided"
        if 'accuracy' in part:
            text += f", {part['correct']}/{part['scored']} correct"
    if bad := len(summary.get('bad_bags', ())):
        text += f"; {bad} bad bag{'s' if bad > 1 else ''} skipped"
    return text
