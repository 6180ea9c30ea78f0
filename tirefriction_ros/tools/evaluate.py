"""`tirefriction evaluate`: the estimator over recorded bags, as JSON and a table."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tirefriction_ros.bagio import BagFormatError, read_recording, resolve_bag
from tirefriction_ros.core.errors import ConfigError, TireFrictionError
from tirefriction_ros.core.pipeline import estimate_recording
from tirefriction_ros.tools.progress import Progress
from tirefriction_ros.tools.simulate import label_truth

if TYPE_CHECKING:
    from collections.abc import Iterator, Mapping, Sequence

    from tirefriction_ros.core.estimator import EventEstimate
    from tirefriction_ros.core.params import ClassifierParams, EstimatorConfig


@dataclass(frozen=True)
class BagResult:
    """The estimates of one bag and the true mu_max of each, where known."""

    bag: str
    path: Path
    estimates: list[EventEstimate]
    truths: list[float | None]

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
        estimates, _ = estimate_recording(recording, config)
    except ConfigError:
        raise  # the configuration is shared by every bag: not this bag's fault
    except Exception as err:  # any damage of one bag is that bag's failure alone
        return BagFailure(name, path, _reason(path, err))
    label = labels.get(name) if labels is not None else None
    truths = [
        # the truth in force when the event ended; a label covers a whole bag
        recording.truth_at(e.t_end_ns) if recording.truth_mu_max is not None
        else (label_truth(label, e.t_end) if label is not None else None)
        for e in estimates
    ]
    return BagResult(name, path, estimates, truths)


def evaluate_fleet(
    paths: Sequence[Path],
    config: EstimatorConfig,
    *,
    labels: Mapping[str, Mapping[str, Any]] | None = None,
    quiet: bool = False,
    strict: bool = False,
    wheel_topic: str | None = None,
    imu_topic: str | None = None,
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

    Returns
    -------
    FleetEvaluation
        The good bags' results and the bad bags' failures, each in the order
        of ``paths``.
    """
    bar = None if quiet or len(paths) < 2 else Progress('evaluate', len(paths))
    fleet = FleetEvaluation([], [])
    for path in paths:
        outcome = evaluate_bag(Path(path), config, labels=labels, wheel_topic=wheel_topic,
                               imu_topic=imu_topic)
        if isinstance(outcome, BagFailure):
            fleet.failures.append(outcome)
            if strict:
                break
        else:
            fleet.results.append(outcome)
        if bar is not None:
            bar.advance(outcome.bag if isinstance(outcome, BagResult) else f'{outcome.bag} (bad)')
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
