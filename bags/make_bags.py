"""Make the sample bags of this folder with the project's simulator; see README.md here.

    python bags/make_bags.py [--out DIR] [--force]

Every bag comes from a seeded campaign, so the same command gives the same
messages on any machine:

- ``paper/``: events 0, 1 (dry) and 18, 19 (soapy) of the paper campaign
  ``config/campaign_paper.yaml``, one bag each, and ``labels.json``;
- ``surface_change/``: ``config/campaign_surface_change.yaml`` as one drive,
  two brakings each on dry, soapy and dry road, and ``labels.json``;
- ``dataspeed/``: the data of ``paper/event_000_dry`` as a Dataspeed
  drive-by-wire log records it: ``dbw_ford_msgs/msg/WheelSpeedReport``
  (float32, rad/s) on ``/vehicle/wheel_speed_report`` and the IMU on
  ``/vehicle/imu/data_raw``, and ``labels.json``.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

from tirefriction_ros.bagio import load_wheel_mappings, read_recording, write_recording
from tirefriction_ros.cli import main as tirefriction

HERE = Path(__file__).resolve().parent
CONFIG = HERE.parent / 'config'
PAPER_EVENTS = '0,1,18,19'
FOREIGN_SOURCE = 'event_000_dry'
FOREIGN_TYPE = 'dbw_ford_msgs/msg/WheelSpeedReport'
FOREIGN_WHEEL_TOPIC = '/vehicle/wheel_speed_report'
FOREIGN_IMU_TOPIC = '/vehicle/imu/data_raw'
PARTS = ('paper', 'surface_change', 'dataspeed')


def write_dataspeed(paper: Path, out: Path) -> None:
    """Rewrite one JointState bag of ``paper`` as a Dataspeed log under ``out``."""
    name = f'{FOREIGN_SOURCE}_dataspeed'
    recording = read_recording(paper / FOREIGN_SOURCE)
    out.mkdir(parents=True)
    write_recording(
        out / name, recording, wheel_topic=FOREIGN_WHEEL_TOPIC,
        wheel_mapping=load_wheel_mappings()[FOREIGN_TYPE], imu_topic=FOREIGN_IMU_TOPIC,
    )
    labels = json.loads((paper / 'labels.json').read_text())
    labels['events'] = [
        {**e, 'bag': name, 'source': FOREIGN_SOURCE, 'wheel_type': FOREIGN_TYPE,
         'wheel_topic': FOREIGN_WHEEL_TOPIC, 'imu_topic': FOREIGN_IMU_TOPIC}
        for e in labels['events'] if e['bag'] == FOREIGN_SOURCE
    ]
    (out / 'labels.json').write_text(json.dumps(labels, indent=2) + '\n')


def make_bags(out: Path, *, force: bool = False) -> None:
    """Write ``paper/``, ``surface_change/`` and ``dataspeed/`` under ``out``."""
    for part in PARTS:
        if (out / part).exists():
            if not force:
                sys.exit(f'make_bags: {out / part} exists; pass --force to make it again')
            shutil.rmtree(out / part)
    steps = (
        ['simulate', str(CONFIG / 'campaign_paper.yaml'), '--out', str(out / 'paper'),
         '--events', PAPER_EVENTS, '--quiet'],
        ['simulate', str(CONFIG / 'campaign_surface_change.yaml'),
         '--out', str(out / 'surface_change'), '--drive', '--quiet'],
    )
    for step in steps:
        print('tirefriction', ' '.join(step))
        if tirefriction(step) != 0:
            sys.exit(1)
    write_dataspeed(out / 'paper', out / 'dataspeed')
    print(f'wrote {out / "dataspeed" / (FOREIGN_SOURCE + "_dataspeed")}')


if __name__ == '__main__':
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--out', type=Path, default=HERE, help='where (default: this folder)')
    parser.add_argument('--force', action='store_true', help='replace the bags there')
    args = parser.parse_args()
    make_bags(args.out, force=args.force)
