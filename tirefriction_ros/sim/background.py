"""A campaign simulated event by event in a background thread, ahead of its playback.

The thread is a daemon and the integration asks a stop event every few
milliseconds of wall time, so neither `BackgroundSimulation.stop` nor the end
of the process waits for a simulation to finish.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING

from tirefriction_ros.sim.errors import SimulationCancelledError
from tirefriction_ros.sim.scenario import simulate_event

if TYPE_CHECKING:
    from collections.abc import Sequence

    from tirefriction_ros.sim.scenario import Campaign, EventSpec, SimulatedEvent


class BackgroundSimulation:
    """Simulate a campaign's events in order in a daemon thread.

    Parameters
    ----------
    campaign : Campaign
        The campaign to simulate.
    specs : sequence of EventSpec, optional
        The events, in the order they are simulated. Default
        ``campaign.events()``.

    Notes
    -----
    An event that fails to simulate keeps its exception, which `result`
    raises; the events after it are still simulated.
    """

    def __init__(self, campaign: Campaign, specs: Sequence[EventSpec] | None = None) -> None:
        self.campaign = campaign
        self.specs = tuple(campaign.events() if specs is None else specs)
        # one slot per event, written once by the thread (a list store is atomic)
        self._outcomes: list[SimulatedEvent | Exception | None] = [None] * len(self.specs)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='simulation', daemon=True)
        self._thread.start()

    def _run(self) -> None:
        for i, spec in enumerate(self.specs):
            if self._stop.is_set():
                return
            try:
                outcome: SimulatedEvent | Exception = simulate_event(
                    self.campaign, spec, cancelled=self._stop.is_set
                )
            except SimulationCancelledError:
                return
            except Exception as err:  # one failed event must not stop the others
                outcome = err
            self._outcomes[i] = outcome

    def result(self, index: int) -> SimulatedEvent | None:
        """Event ``index``, or None while it is not simulated yet.

        Raises
        ------
        Exception
            Whatever the simulation of that event raised.
        """
        outcome = self._outcomes[index]
        if isinstance(outcome, Exception):
            raise outcome
        return outcome

    @property
    def running(self) -> bool:
        """Whether the thread is still simulating."""
        return self._thread.is_alive()

    def stop(self, timeout_s: float = 1.0) -> bool:
        """Ask the thread to stop, wait for it at most ``timeout_s``; True if it has ended.

        Parameters
        ----------
        timeout_s : float, optional
            Longest wait, s. Default 1. The thread is a daemon: one that is
            still running does not keep the process alive.
        """
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=max(timeout_s, 0.0))
        return not self._thread.is_alive()
