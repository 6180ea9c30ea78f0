"""`tirefriction simulate`: one rosbag2 MCAP directory per braking event, plus labels.json.

With ``--drive``, every event of the campaign goes into one bag instead, on one
timeline (`tirefriction_ros.sim.drive.join_events`).
"""

from __future__ import annotations

import json
import math
import os
from concurrent.futures import ProcessPoolExecutor
from typing import TYPE_CHECKING, Any

from tirefriction_ros.bagio import write_recording
from tirefriction_ros.sim.drive import join_events
from tirefriction_ros.sim.errors import ScenarioError
from tirefriction_ros.sim.scenario import Campaign, EventSpec, SimulatedEvent, simulate_event
from tirefriction_ros.tools.progress import Progress

if TYPE_CHECKING:
    from collections.abc import Iterator, Mapping, Sequence
    from pathlib import Path

LABELS = 'labels.json'


def _simulate(args: tuple[Campaign, Any]) -> SimulatedEvent:
    campaign, spec = args
    return simulate_event(campaign, spec)


def select_events(campaign: Campaign, only: Sequence[int] | None = None) -> list[EventSpec]:
    """The campaign's events, or those of the indices ``only``, in campaign order.

    The events keep the parameters, seeds and names they have in the whole
    campaign, so a selection gives the same bags as the whole campaign does.

    Raises
    ------
    ScenarioError
        If an index is not one of the campaign's events.
    """
    specs = campaign.events()
    if only is None:
        return specs
    bad = sorted({i for i in only if not 0 <= i < len(specs)})
    if bad:
        msg = (f'campaign {campaign.name!r} has events 0 to {len(specs) - 1}, '
               f'not {", ".join(map(str, bad))}')
        raise ScenarioError(msg)
    wanted = set(only)
    return [spec for spec in specs if spec.index in wanted]


def simulated_events(
    campaign: Campaign, jobs: int | None = None, only: Sequence[int] | None = None
) -> Iterator[SimulatedEvent]:
    """Simulate the events of a campaign (see `select_events`), in order, on ``jobs`` processes."""
    specs = select_events(campaign, only)
    workers = min(jobs or os.cpu_count() or 1, len(specs))
    if workers <= 1:
        yield from (simulate_event(campaign, spec) for spec in specs)
        return
    with ProcessPoolExecutor(workers) as pool:
        yield from pool.map(_simulate, [(campaign, spec) for spec in specs])


def simulate_campaign(
    campaign: Campaign, out: Path, *, jobs: int | None = None, quiet: bool = False,
    only: Sequence[int] | None = None,
) -> list[dict[str, Any]]:
    """Write the campaign's bags under ``out`` and return the labels.

    ``only``: the indices of the events to write (see `select_events`);
    None by default: every event.

    Raises
    ------
    ScenarioError
        If ``out`` already holds bags of a campaign, or an index is not an event.
    """
    specs = select_events(campaign, only)
    _claim(out)
    bar = None if quiet else Progress(f'simulate {campaign.name}', len(specs))
    labels: list[dict[str, Any]] = []
    for event in simulated_events(campaign, jobs, only):
        write_recording(out / event.spec.name, event.recording)
        labels.append(event.label)
        if bar is not None:
            bar.advance(event.spec.name)
    _write_labels(out, campaign, labels)
    return labels


def simulate_drive(
    campaign: Campaign, out: Path, *, gap_s: float = 1.0, jobs: int | None = None,
    quiet: bool = False, only: Sequence[int] | None = None,
) -> list[dict[str, Any]]:
    """Write the campaign's events as one drive, the bag ``out/<campaign name>``.

    The events (those of ``only``, as in `simulate_campaign`) follow each
    other in campaign order, ``gap_s`` apart; the labels in
    ``out/labels.json`` name that bag and give each event's ``t_start`` and
    ``t_end`` on the drive's timeline, s.

    Raises
    ------
    ScenarioError
        If ``out`` already holds bags of a campaign, an index is not an
        event, or ``gap_s`` is invalid.
    """
    specs = select_events(campaign, only)
    if not (math.isfinite(gap_s) and gap_s >= 0):
        msg = f'the gap between brakings must be a finite number >= 0 s, got {gap_s!r}'
        raise ScenarioError(msg)
    _claim(out)
    bar = None if quiet else Progress(f'simulate {campaign.name} drive', len(specs))
    events = []
    for event in simulated_events(campaign, jobs, only):
        events.append(event)
        if bar is not None:
            bar.advance(event.spec.name)
    drive = join_events(events, gap_s)
    labels = [{**label, 'event': label['bag'], 'bag': campaign.name} for label in drive.labels]
    write_recording(out / campaign.name, drive.recording)
    _write_labels(out, campaign, labels, gap_s=gap_s)
    return labels


def _claim(out: Path) -> None:
    if (out / LABELS).exists():
        msg = f'output directory {str(out)!r} already holds a campaign ({LABELS}); choose another'
        raise ScenarioError(msg)
    out.mkdir(parents=True, exist_ok=True)


def _write_labels(out: Path, campaign: Campaign, labels: list[dict[str, Any]],
                  **extra: object) -> None:
    document = {
        'campaign': campaign.name,
        'seed': campaign.seed,
        'truth_topic': campaign.truth_topic,
        **extra,
        'events': labels,
    }
    (out / LABELS).write_text(json.dumps(document, indent=2) + '\n')


def read_labels(path: Path) -> dict[str, dict[str, Any]]:
    """Read a labels.json into ``{bag name: label}``.

    The events of a drive share one bag; its label is then
    ``{'bag': name, 'segments': [the events' labels, in time order]}``.

    Raises
    ------
    ScenarioError
        If the file is missing or malformed.
    """
    try:
        document = json.loads(path.read_text())
        by_bag: dict[str, list[dict[str, Any]]] = {}
        for event in document['events']:
            by_bag.setdefault(str(event['bag']), []).append(event)
        return {
            bag: events[0] if len(events) == 1 else {
                'bag': bag, 'segments': sorted(events, key=lambda e: float(e['t_start'])),
            }
            for bag, events in by_bag.items()
        }
    except FileNotFoundError:
        msg = f'labels file {str(path)!r} does not exist'
        raise ScenarioError(msg) from None
    except (OSError, ValueError, KeyError, TypeError) as err:
        msg = f'labels file {str(path)!r} is malformed: {err}'
        raise ScenarioError(msg) from None


def label_truth(label: Mapping[str, Any], t_s: float) -> float:
    """The true mu_max a label gives at ``t_s``, s: a drive's is that of the event under way.

    Raises
    ------
    ScenarioError
        If the label has no ``mu_max``.
    """
    segments = label.get('segments', [label])
    started = [s for s in segments if float(s.get('t_start', -math.inf)) <= t_s]
    try:
        return float((started or segments)[-1]['mu_max'])
    except (KeyError, TypeError, ValueError):
        msg = f'label of bag {label.get("bag")!r} has no valid mu_max'
        raise ScenarioError(msg) from None
