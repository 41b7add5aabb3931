"""One run of a sweep (:class:`SweepJob`): the record the sweep (``sweep.py``) expands and its
executors (``sweep_exec.py``) run, in a module of its own so neither imports the other for it."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SweepJob:
    """One run of a sweep; ``job_id`` names its folder and its CSV row."""

    mission: str
    mode: str
    condition: str
    start: str | None
    goal: str | None
    seed: int
    overrides: tuple[str, ...]
    #: ``sim.scene`` of this run; None: the mission's own (and no part of the job id)
    scene: str | None = None

    @property
    def job_id(self) -> str:
        pair = "mission-pair" if self.start is None else f"{self.start}-{self.goal}"
        scene = "" if self.scene is None else f"__{self.scene}"
        return f"{self.condition}__{pair}__s{self.seed}{scene}"

    def mission_overrides(self) -> list[str]:
        """The ``--set`` overrides that turn the base mission into this job."""
        result = [*self.overrides, f"condition={self.condition}", f"seed={self.seed}"]
        if self.start is not None:
            result += [f"start={self.start}", f"goal={self.goal}"]
        if self.scene is not None:
            result.append(f"sim.scene={self.scene}")
        return result


__all__ = ["SweepJob"]
