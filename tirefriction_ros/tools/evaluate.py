"""`tirefriction evaluate`: the estimator over recorded bags, as JSON and a table."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tirefriction_ros.bagio import read_recording, resolve_bag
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


def bag_name(path: Path) -> str:
    """The name a bag goes by in results: its directory name, or the file's stem."""
    return path.stem if path.suffix == '.mcap' else path.name


def evaluate_bags(
    paths: Sequence[Path],
    config: EstimatorConfig,
    *,
    labels: Mapping[str, Mapping[str, Any]] | None = None,
    quiet: bool = False,
    wheel_topic: str | None = None,
    imu_topic: str | None = None,
) -> list[BagResult]:
    """Run the estimator on each bag.

    Parameters
    ----------
    paths : sequence of Path
        rosbag2 directories or ``.mcap`` files.
    config : EstimatorConfig
        Estimator configuration.
    labels : mapping, optional
        ``{bag name: label}`` whose ``mu_max`` is the truth for bags that do
        not carry ``/vehicle/truth/mu_max``.
    quiet : bool, optional
        Draw no progress bar.
    wheel_topic, imu_topic : str, optional
        The wheel-speed and IMU topics of every bag; None by default: found
        by type in each bag (see `tirefriction_ros.bagio.resolve_topics`).

    Raises
    ------
    BagFormatError
        If a bag is missing, corrupt, has no wheel speeds, or its topics
        cannot be resolved.
    """
    resolved = [resolve_bag(Path(p)) for p in paths]
    bar = None if quiet else Progress('evaluate', len(resolved))
    results = []
    for path in resolved:
        recording = read_recording(path, config.wheels.names, wheel_topic=wheel_topic,
                                   imu_topic=imu_topic)
        estimates, _ = estimate_recording(recording, config)
        name = bag_name(path)
        label = labels.get(name) if labels is not None else None
        truths = [
            # the truth in force when the event ended; a label covers a whole bag
            recording.truth_at(e.t_end_ns) if recording.truth_mu_max is not None
            else (label_truth(label, e.t_end) if label is not None else None)
            for e in estimates
        ]
        results.append(BagResult(name, path, estimates, truths))
        if bar is not None:
            bar.advance(name)
    return results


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


def evaluation_document(results: Sequence[BagResult], config: EstimatorConfig) -> dict[str, Any]:
    """The `evaluate --json` document: events, a summary and the parameters used."""
    params = config.classifier
    events = [event_record(r, e, t, params) for r in results for e, t in r.labelled()]
    decided = [e for e in events if e['surface'] is not None]
    scored = [e for e in decided if e.get('correct') is not None]
    summary: dict[str, Any] = {
        'bags': len(results),
        'events': len(events),
        'decided': len(decided),
        'bags_without_event': sorted(r.bag for r in results if not r.estimates),
    }
    if scored:
        right = sum(1 for e in scored if e['correct'])
        summary['scored'] = len(scored)
        summary['correct'] = right
        summary['accuracy'] = right / len(scored)
    return {'events': events, 'summary': summary, 'parameters': config.to_flat()}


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
    return text
