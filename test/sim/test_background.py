"""BackgroundSimulation: the campaign's events in order, and a stop that does not wait."""

from __future__ import annotations

import dataclasses
import threading
import time
from typing import TYPE_CHECKING, Any

import pytest
from numpy.testing import assert_array_equal

from tirefriction_ros.sim import background
from tirefriction_ros.sim.background import BackgroundSimulation
from tirefriction_ros.sim.scenario import campaign_from_dict, simulate_event

if TYPE_CHECKING:
    from collections.abc import Callable

#: Generous: a stopped simulation ends within milliseconds, whatever the machine.
TIMEOUT_S = 120.0


def campaign_tree(**overrides: Any) -> dict[str, Any]:
    tree: dict[str, Any] = {
        'name': 'two', 'seed': 5, 'speed_mps': [14.0, 16.0], 'ramp_s': [0.6, 0.8],
        'coast_s': 0.2,
        'surfaces': [{'name': 'dry', 'count': 2, 'mu_max': [0.9, 1.0], 'stiffness': [30, 32]}],
    }
    tree.update(overrides)
    return tree


def wait_until(condition: Callable[[], bool], timeout_s: float = TIMEOUT_S) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not condition():
        time.sleep(0.01)
    return condition()


def test_simulates_every_event_in_order_as_simulate_event_does() -> None:
    campaign = campaign_from_dict(campaign_tree())
    simulation = BackgroundSimulation(campaign)
    assert wait_until(lambda: not simulation.running)
    for i, spec in enumerate(campaign.events()):
        event = simulation.result(i)
        assert event is not None, i
        assert event.spec == spec
        expected = simulate_event(campaign, spec)
        assert_array_equal(event.recording.omega_radps, expected.recording.omega_radps)


def test_a_failed_event_keeps_its_error_and_the_next_is_simulated() -> None:
    campaign = campaign_from_dict(campaign_tree())
    first, second = campaign.events()
    simulation = BackgroundSimulation(campaign, [dataclasses.replace(first, ramp_s=0.0), second])
    assert wait_until(lambda: not simulation.running)
    with pytest.raises(ZeroDivisionError):
        simulation.result(0)
    event = simulation.result(1)
    assert event is not None and event.spec == second


def test_stop_interrupts_the_event_being_simulated(monkeypatch: pytest.MonkeyPatch) -> None:
    # 60 s of coasting: over 10^5 integration steps, seconds of work on any machine
    campaign = campaign_from_dict(campaign_tree(coast_s=60.0, speed_mps=[30.0, 30.0]))
    entered = threading.Event()

    def simulate_and_tell(*args: Any, **kwargs: Any) -> Any:
        entered.set()
        return simulate_event(*args, **kwargs)

    monkeypatch.setattr(background, 'simulate_event', simulate_and_tell)
    simulation = BackgroundSimulation(campaign)
    assert entered.wait(TIMEOUT_S)
    start = time.monotonic()
    assert simulation.stop(timeout_s=TIMEOUT_S)
    elapsed = time.monotonic() - start
    # the event was cut short, not waited for: neither it nor the next one exists
    assert simulation.result(0) is None, f'stop waited {elapsed:.3f} s for the event to finish'
    assert simulation.result(1) is None
    assert not simulation.running

