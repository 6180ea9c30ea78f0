"""The parameters of the vehicle simulator node, in the schema of `tirefriction_ros.core.schema`.

They are the node's own settings, so the group has no prefix: ``rate``,
``gap_s`` and so on. Only ``rate`` and ``truth`` and ``loop`` may change at
run time.
"""

from __future__ import annotations

from dataclasses import dataclass

from tirefriction_ros.core.schema import ParamGroup, param


@dataclass(frozen=True)
class SimulatorParams(ParamGroup):
    """How `vehicle_sim_node` plays a campaign."""

    campaign: str = param('', 'Campaign YAML; empty: the embedded paper campaign.',
                          read_only=True)
    seed: int = param(-1, "Campaign seed; -1: the campaign's own.", low=-1, high=2**31 - 1,
                      integer=True, read_only=True)
    rate: float = param(1.0, 'Speed of playback, times real time.', low=0.1, high=100.0)
    gap_s: float = param(1.0, 'Simulated pause between events, s.', low=0.0, high=3600.0)
    loop: bool = param(False, 'Start the campaign over when it is done.')
    publish_clock: bool = param(
        False, 'Publish the simulated time on /clock, for nodes with use_sim_time.',
        read_only=True,
    )
    truth: bool = param(True, 'Publish the true mu_max on /vehicle/truth/mu_max.')
    wait_for_subscribers: int = param(
        0, 'Hold playback until this many subscribers see the wheel speeds.', low=0, high=100,
        integer=True, read_only=True,
    )
    exit_when_done: bool = param(
        False, 'Shut down 1 s after the campaign is done (for scripted runs).', read_only=True
    )
