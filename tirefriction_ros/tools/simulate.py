"""`tirefriction simulate`: one rosbag2 MCAP directory per braking event, plus labels.json."""

from __future__ import annotations

import json
import os
from concurrent.futures import ProcessPoolExecutor
from typing import TYPE_CHECKING, Any

from tirefriction_ros.bagio import write_recording
from tirefriction_ros.sim.errors import ScenarioError
from tirefriction_ros.sim.scenario import Campaign, SimulatedEvent, simulate_event
from tirefriction_ros.tools.progress import Progress

if TYPE_CHECKING:
    from collections.abc import Iterator
    from pathlib import Path

LABELS = 'labels.json'


def _simulate(args: tuple[Campaign, Any]) -> SimulatedEvent:
    campaign, spec = args
    return simulate_event(campaign, spec)


def simulated_events(campaign: Campaign, jobs: int | None = None) -> Iterator[SimulatedEvent]:
    """Simulate every event of a campaign, in order, on ``jobs`` processes."""
    specs = campaign.events()
    workers = min(jobs or os.cpu_count() or 1, len(specs))
    if workers <= 1:
        yield from (simulate_event(campaign, spec) for spec in specs)
        return
    with ProcessPoolExecutor(workers) as pool:
        yield from pool.map(_simulate, [(campaign, spec) for spec in specs])


def simulate_campaign(
    campaign: Campaign, out: Path, *, jobs: int | None = None, quiet: bool = False
) -> list[dict[str, Any]]:
    """Write the campaign's bags under ``out`` and return the labels.

    Raises
    ------
    ScenarioError
        If ``out`` already holds bags of a campaign.
    """
    if (out / LABELS).exists():
        msg = f'output directory {str(out)!r} already holds a campaign ({LABELS}); choose another'
        raise ScenarioError(msg)
    out.mkdir(parents=True, exist_ok=True)
    specs = campaign.events()
    bar = None if quiet else Progress(f'simulate {campaign.name}', len(specs))
    labels: list[dict[str, Any]] = []
    for event in simulated_events(campaign, jobs):
        write_recording(out / event.spec.name, event.recording)
        labels.append(event.label)
        if bar is not None:
            bar.advance(event.spec.name)
    document = {
        'campaign': campaign.name,
        'seed': campaign.seed,
        'truth_topic': campaign.truth_topic,
        'events': labels,
    }
    (out / LABELS).write_text(json.dumps(document, indent=2) + '\n')
    return labels


def read_labels(path: Path) -> dict[str, dict[str, Any]]:
    """Read a labels.json into ``{bag name: label}``.

    Raises
    ------
    ScenarioError
        If the file is missing or malformed.
    """
    try:
        document = json.loads(path.read_text())
        return {str(e['bag']): e for e in document['events']}
    except FileNotFoundError:
        msg = f'labels file {str(path)!r} does not exist'
        raise ScenarioError(msg) from None
    except (OSError, ValueError, KeyError, TypeError) as err:
        msg = f'labels file {str(path)!r} is malformed: {err}'
        raise ScenarioError(msg) from None
