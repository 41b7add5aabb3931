"""The lockstep backend: the simulator in-process, advanced only when the agent waits.

The navigator talks to :class:`~uasnav.missions.sim_vehicle.SimVehicle` (the same PX4-like
commander MAVLink clients meet) and reads frames rendered on demand at the current simulated
time, so a mission is deterministic for a seed and runs as fast as the CPU allows. The link-loss
fault cuts the in-process link; the failsafe watch then steps the simulator, noting each mode
the commander goes through, until the vehicle has disarmed.
"""

from __future__ import annotations

import contextlib
import math

import numpy as np

from uasnav.errors import SimError
from uasnav.link.frame_source import CallableFrameSource
from uasnav.missions.backend import MissionBackend, MissionLink, VehicleFailsafe
from uasnav.missions.px4_modes import FLIGHT_MODES
from uasnav.missions.sim_process import mission_params
from uasnav.missions.sim_vehicle import SimVehicle
from uasnav.sim.simulator import SimConfig, Simulator
from uasnav.sim.world_scene import flown_scene

#: how long the failsafe watch lets the vehicle's own failsafe play out (simulated seconds)
FAILSAFE_WATCH_S = 180.0
#: the watch's step (simulated seconds)
FAILSAFE_WATCH_STEP_S = 0.5


class LockstepBackend(MissionBackend):
    """See the module docstring."""

    mode = "lockstep"

    def sim_config(self) -> SimConfig:
        spec, start = self.plan.spec, self.plan.start
        scene = flown_scene(self.plan.world, spec.sim.scene, spec.sim.renderer)
        renderer = spec.sim.renderer
        if renderer == "auto":
            # Lockstep frames are rendered on demand and nobody watches them: for flat ground the
            # exact homography (the same frames as EGL within a pixel, tests/sim) costs ~2 ms
            # instead of 19. warp ignores 3D geometry, so a 3D scene gets EGL (or TinyRenderer).
            renderer = "warp" if scene == "flat" else "auto"
        self.report.extra["scene"] = scene
        return SimConfig(
            world=str(self.plan.world_dir),
            condition=spec.condition_name,
            speed_factor=math.inf,
            gps=spec.sim.gps,
            renderer=renderer,
            scene=scene,
            render_on_demand=True,
            stream_port=None,
            mavlink=None,
            log_dir=str(self.out / "sim"),
            seed=spec.seed,
            params=mission_params(spec),
            start_position_enu_m=(start.center_east_m, start.center_north_m, 0.0),
            start_heading_deg=0.0,
            camera_pitch_deg=spec.sim.camera_pitch_deg,
        )

    def _open(self, stack: contextlib.ExitStack) -> MissionLink:
        sim = stack.enter_context(Simulator(self.sim_config(), world=self.plan.world))
        if sim.camera is None:
            raise SimError("the lockstep simulator has no camera; the world must have a mosaic")
        vehicle = SimVehicle(sim)
        stack.callback(vehicle.close)

        def render() -> tuple[float, np.ndarray]:
            frame = sim.render_frame()
            return frame.timestamp_s, frame.image_bgr  # type: ignore[return-value]

        def watch_failsafe() -> VehicleFailsafe:
            # The agent is out of the loop: let the vehicle's own failsafe play out, noting each
            # mode it goes through (it ends in Hold once it has landed and disarmed).
            modes: list[str] = []
            deadline_s = sim.time_s + FAILSAFE_WATCH_S
            while sim.commander.status().armed and sim.time_s < deadline_s:
                label = FLIGHT_MODES[sim.commander.status().mode].value
                if not modes or modes[-1] != label:
                    modes.append(label)
                sim.advance(FAILSAFE_WATCH_STEP_S)
            status = sim.commander.status()
            after = [m for m in modes if m != "offboard"]
            return VehicleFailsafe(
                mode=after[0] if after else FLIGHT_MODES[status.mode].value,
                modes=tuple(modes),
                reason=status.failsafe,
            )

        return MissionLink(
            vehicle=vehicle,
            frames=CallableFrameSource(render),
            cut_link=vehicle.cut_link,
            watch_failsafe=watch_failsafe,
            ground_truth_path=self.out / "sim" / "ground_truth.csv",
        )


__all__ = ["FAILSAFE_WATCH_S", "LockstepBackend"]
