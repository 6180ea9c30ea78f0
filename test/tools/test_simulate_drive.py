"""`tirefriction simulate --drive`: several brakings and a change of road in one bag."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import pytest
import yaml

from tirefriction_ros.cli import main

ROOT = Path(__file__).resolve().parents[2]
SURFACE_CHANGE = ROOT / 'config' / 'campaign_surface_change.yaml'


def dry_soapy_dry(tmp_path: Path) -> Path:
    """The surface-change campaign with one braking per stretch."""
    tree = yaml.safe_load(SURFACE_CHANGE.read_text())
    for surface in tree['surfaces']:
        surface['count'] = 1
    path = tmp_path / 'change.yaml'
    path.write_text(yaml.safe_dump(tree))
    return path


@pytest.fixture(scope='module')
def drives(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The same drive with the truth topic and without it."""
    tmp = tmp_path_factory.mktemp('drive')
    campaign = dry_soapy_dry(tmp)
    for out, extra in ((tmp / 'truth', []), (tmp / 'blind', ['--no-truth'])):
        assert main(['simulate', str(campaign), '--out', str(out), '--drive', '--gap', '2',
                     '--quiet', '--jobs', '1', *extra]) == 0
    return tmp / 'truth', tmp / 'blind'


def test_drive_is_one_bag_with_labelled_segments(drives: tuple[Path, Path]) -> None:
    out, _ = drives
    assert sorted(p.name for p in out.iterdir()) == ['labels.json', 'surface_change']
    labels = json.loads((out / 'labels.json').read_text())
    assert labels['gap_s'] == 2.0
    events = labels['events']
    assert [e['bag'] for e in events] == ['surface_change'] * 3
    assert [e['surface'] for e in events] == ['dry', 'soapy', 'dry']
    assert [e['event'] for e in events] == ['event_000_dry', 'event_001_soapy', 'event_002_dry']
    # one after another, the gap apart (from the last sample to the next event's stamp 0)
    for before, after in itertools.pairwise(events):
        assert 2.0 < after['t_start'] - before['t_end'] < 2.2


def test_evaluate_decides_each_braking_of_the_drive_on_its_own_road(
    drives: tuple[Path, Path], tmp_path: Path
) -> None:
    out, blind = drives
    labels = json.loads((out / 'labels.json').read_text())['events']
    documents = []
    for args in ([str(out)], [str(blind), '--labels', str(blind / 'labels.json')]):
        json_out = tmp_path / 'eval.json'
        assert main(['evaluate', *args, '--json', str(json_out), '--quiet']) == 0
        documents.append(json.loads(json_out.read_text()))
    for document in documents:
        events = document['events']
        assert len(events) == 3, events
        # the truth of each event is that of its own stretch of road, from the topic or labels
        assert [e['truth_mu_max'] for e in events] == pytest.approx([e['mu_max'] for e in labels])
        assert [e['truth_surface'] for e in events] == ['dry', 'lubricated', 'dry']
        assert all(e['surface'] is not None for e in events), events
    assert [e['k'] for e in documents[0]['events']] == [e['k'] for e in documents[1]['events']]
