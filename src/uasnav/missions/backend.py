"""Where a mission flies: the :class:`MissionBackend` contract the one mission flow runs on.

A backend is a context manager. Entering it starts the vehicle side and connects the agent's
side to it; what it yields (:class:`MissionLink`) is all the flow needs: the vehicle, the camera
frames, the link-loss fault switch, a watch on the vehicle's own failsafe and where ground truth
will be. Leaving it ends everything it started, in reverse order, whatever happened (an
:class:`contextlib.ExitStack` holds each resource the moment it exists).

* :class:`~uasnav.missions.lockstep.LockstepBackend`: the simulator in-process, stepped by the
  agent (deterministic for a seed);
* :class:`~uasnav.missions.sitl.SitlBackend`: the simulator as its own process, MAVSDK over
  UDP through the recording relay, the camera's MJPEG stream;
* :class:`~uasnav.missions.real.RealBackend`: a real (or any MAVLink) vehicle and a camera URL,
  with the pre-flight checks; no ground truth.
"""

from __future__ import annotations

import abc
import contextlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Literal

from uasnav.agent.navigation_log import AgentFailsafe
from uasnav.agent.sighting import SightingRecognizer
from uasnav.link.frame_source import FrameSource
from uasnav.link.vehicle import Vehicle
from uasnav.missions.agent_setup import StopAction
from uasnav.missions.plan import MissionPlan

BackendMode = Literal["lockstep", "sitl", "real"]


@dataclass(frozen=True)
class VehicleFailsafe:
    """What the vehicle's own failsafe did once the agent had lost the link."""

    #: the first mode the vehicle took after the cut (a :class:`~uasnav.link.vehicle.FlightMode`
    #: value: ``land``, ``return``, ``hold`` ...), or its mode at the end when it changed none
    mode: str | None
    #: every mode seen after the cut, in order
    modes: tuple[str, ...] = ()
    #: the autopilot's own reason, where the backend can read it
    reason: str | None = None


@dataclass(frozen=True)
class MissionLink:
    """What a backend yields: the agent's view of the flight, and the hooks of the flow."""

    vehicle: Vehicle
    frames: FrameSource
    #: the link-loss fault: from now on nothing reaches the vehicle and nothing comes back
    cut_link: Callable[[], None]
    #: after the navigator stopped on a cut link: let the vehicle's own failsafe play out, watched
    watch_failsafe: Callable[[], VehicleFailsafe]
    #: the simulator's ground truth (complete once the backend is left); None for a real vehicle
    ground_truth_path: Path | None
    #: why the vehicle's own process ended by itself (a simulator killed or crashed), or None while
    #: it runs (or where the backend has no such process): the run is then an ``error`` that says
    #: so, not a lost link
    vehicle_process_ended: Callable[[], str | None] = lambda: None


@dataclass
class BackendReport:
    """What a backend tells the results: extra facts and the files it wrote (name -> path)."""

    extra: dict[str, Any] = field(default_factory=dict)
    files: dict[str, str] = field(default_factory=dict)


class MissionBackend(abc.ABC):
    """See the module docstring. Subclasses implement :meth:`_open`."""

    mode: ClassVar[BackendMode]
    #: the navigator's failsafe, when the backend overrides the mission's
    failsafe: AgentFailsafe | None = None
    #: what SIGINT/SIGTERM does in flight: a simulated vehicle is dropped at once ("abort", the
    #: simulator stops with it); a real one holds, then lands ("failsafe")
    on_stop: ClassVar[StopAction] = "abort"

    def __init__(self, plan: MissionPlan, out: Path, *, progress: bool = False) -> None:
        self.plan = plan
        self.out = out
        self.progress = progress
        self.report = BackendReport()
        self._stack: contextlib.ExitStack | None = None

    @property
    def label(self) -> str:
        """How the progress display names this run."""
        return self.mode

    def preflight(self, recognizer: SightingRecognizer) -> None:
        """Checks before arming, with the mission's recognizer; raise to refuse (default: none)."""
        return None

    @abc.abstractmethod
    def _open(self, stack: contextlib.ExitStack) -> MissionLink:
        """Start the vehicle side and connect to it, pushing every clean-up onto ``stack``."""

    def _close(self) -> None:
        """After everything is stopped: note the files written (default: nothing)."""
        return None

    def __enter__(self) -> MissionLink:
        stack = contextlib.ExitStack()
        try:
            link = self._open(stack)
        except BaseException:
            stack.close()
            self._close()
            raise
        self._stack = stack
        return link

    def __exit__(self, *exc: object) -> None:
        stack, self._stack = self._stack, None
        try:
            if stack is not None:
                stack.close()
        finally:
            self._close()


__all__ = ["BackendMode", "BackendReport", "MissionBackend", "MissionLink", "VehicleFailsafe"]
