"""Mission files: one YAML document per mission, validated at load.

A mission says where to fly (world, start and goal landmarks), in which conditions (the
reference epoch of the satellite tiles and the flight's :class:`~uasnav.perturbation.Perturbation`),
how (altitude, cruise speed, policy, vision preset) and when to give up (time limit, lost
handling, failsafe). Errors name the key, the value and the file (:func:`load_mission`).

The catalog (``uasnav/missions/catalog/*.yaml``, package data) holds named missions;
:func:`resolve_mission` accepts a catalog name or a file path.
"""

from __future__ import annotations

import logging
from importlib import resources
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, field_validator, model_validator

from uasnav.config import FrozenModel, apply_overrides, read_yaml, validate_mapping
from uasnav.errors import ConfigError
from uasnav.perturbation import CONDITIONS, Perturbation
from uasnav.world.grid import LANDMARK_ID_FORM, parse_landmark_id

_log = logging.getLogger(__name__)

Failsafe = Literal["return", "land"]
#: Faults a test (or a curious user) can inject into a run.

MissionMode = Literal["sitl", "lockstep"]


class PolicySpec(FrozenModel):
    """Which policy chooses the next direction.

    ``kind: dcqn`` loads ``checkpoint`` (which must exist when given); without one, a cached
    checkpoint for the world and goal, trained on the fly when absent and ``train_if_missing``;
    ``kind: oracle`` uses the grid's shortest path (the upper bound a learned policy is measured
    against, and the default where no trained checkpoint ships).
    """

    kind: Literal["dcqn", "oracle"] = "dcqn"
    checkpoint: str | None = None
    train_if_missing: bool = True
    actions: Literal[4, 8] = 4


class VisionSpec(FrozenModel):
    """How the agent recognises landmarks.

    ``preset`` was called ``backend`` until "backend" came to mean where a mission flies
    (lockstep, SITL, a real drone); the old key is still read, with a deprecation warning.
    """

    preset: str = Field(
        default="dense",
        min_length=1,
        description="uasnav.vision preset (dense, sift, sift-fast, sift-full, orb, xfeat ...) or a cascade "
        "'sift>xfeat'",
    )
    frame_rate_hz: float = Field(default=5.0, gt=0.0, le=60.0, description="frames the navigator processes")
    fusion: bool = Field(
        default=True,
        description="landmark decisions on the evidence fused over frames (false: on each frame alone)",
    )
    candidates: Literal["neighbours", "path"] = Field(
        default="neighbours", description="match against the 4 neighbours (paper) or current + target"
    )
    # 2 atan(48 / 60): the simulator's default camera, which sees a 96 m x 72 m tile from 60 m.
    camera_hfov_deg: float | None = Field(
        default=77.3196,
        gt=1.0,
        lt=170.0,
        description="the camera's calibrated horizontal field of view; with the altitude it gives each "
        "frame's ground sample distance (fits of the wrong scale are refused) and frames are rectified by "
        "attitude. null: unknown",
    )
    camera_pitch_deg: float | None = Field(
        default=None,
        ge=-90.0,
        le=0.0,
        description="the camera's pitch on its mount the agent rectifies with (-90 straight down); "
        "null: sim.camera_pitch_deg on the simulator's backends, -90 on a real drone",
    )
    rectify: bool = Field(
        default=True,
        description="rectify every frame by the attitude of its moment (needs camera_hfov_deg); false: the "
        "image centre's offset, tilt-corrected by the body's attitude only (a nadir camera)",
    )

    @model_validator(mode="before")
    @classmethod
    def _renamed_backend(cls, data: Any) -> Any:
        if isinstance(data, dict) and "backend" in data:
            if "preset" in data:
                raise ValueError(
                    "give vision.preset only: vision.backend is its old name "
                    f"(got backend={data['backend']!r} and preset={data['preset']!r})"
                )
            _log.warning(
                "mission key vision.backend is deprecated, call it vision.preset (backend=%r)",
                data["backend"],
            )
            data = {("preset" if key == "backend" else key): value for key, value in data.items()}
        return data

    @field_validator("preset")
    @classmethod
    def _known_preset(cls, value: str) -> str:
        from uasnav.errors import VisionError
        from uasnav.vision.recognizer import preset_chain

        try:
            preset_chain(value)
        except VisionError as error:
            raise ValueError(str(error)) from None
        return value


class LostSpec(FrozenModel):
    """When the navigator considers itself lost, and how often it may try to recover."""

    travel_factor: float = Field(default=1.5, gt=1.0, le=10.0, description="x the expected travel distance")
    max_relocalisations: int = Field(default=3, ge=0, le=20)
    blank_frames_before_hold: int = Field(default=10, ge=1, le=1000)
    climb_factor: float = Field(
        default=1.6,
        ge=1.0,
        le=5.0,
        description="from the second relocalisation try on, climb to this x the mission altitude (under "
        "safety.max_altitude_m) for a wider view; 1: never climb",
    )


class SafetySpec(FrozenModel):
    """Caps the agent enforces on itself (the autopilot has its own)."""

    geofence_margin_m: float = Field(default=30.0, ge=0.0, le=1000.0)
    max_speed_m_s: float = Field(default=8.0, gt=0.0, le=30.0)
    max_altitude_m: float = Field(default=120.0, gt=0.0, le=500.0)
    min_altitude_m: float = Field(default=10.0, ge=0.0, le=500.0)


class SimSpec(FrozenModel):
    """Simulator options a mission may set (passed to ``uasnav.sim``)."""

    speed_factor: float = Field(default=1.0, gt=0.0, le=100.0, description="SITL real-time factor")
    # "warp" is the exact homography of the flat textured ground the PyBullet renderers draw
    # (docs/camera.md): the same frames, about 20x cheaper, which is what lockstep sweeps need.
    renderer: Literal["auto", "egl", "tiny", "warp"] = "auto"
    # What the camera sees (docs/camera.md, "The 3D scene"): "3d" draws houses, trees and cars
    # as geometry (parallax, occlusion, walls), "flat" the orthophoto on the ground plane. A world
    # without 3D objects (imagery without buildings.geojson) is flown flat whatever this says;
    # "auto" is 3d for a procedural world and flat otherwise (sim.world_scene.flown_scene).
    scene: Literal["auto", "flat", "3d"] = Field(
        default="auto",
        description="flat: the ground mosaic; 3d: houses, trees and cars as geometry (not with renderer "
        "warp); auto: 3d for a procedural world (unless renderer warp), flat for imagery",
    )
    camera_rate_hz: float | None = Field(
        default=None,
        gt=0.0,
        le=240.0,
        description="sitl camera frames per second; None: 2 x vision.frame_rate_hz",
    )
    camera_pitch_deg: float = Field(
        default=-90.0,
        ge=-90.0,
        le=0.0,
        description="the simulated camera's pitch on its body mount: -90 straight down, -70 tilted 20 deg "
        "toward the nose",
    )
    gps: bool = Field(default=False, description="GPS-denied by default, as in the paper")
    # On top of the failsafes every mission sets (missions/sim_process.py:mission_params: offboard
    # loss and data-link loss land, or return with GPS and failsafe: return).
    params: dict[str, float] = Field(
        default_factory=dict, description="PX4 parameters of the vehicle, e.g. {MPC_XY_CRUISE: 6}"
    )

    @field_validator("params")
    @classmethod
    def _known_params(cls, value: dict[str, float]) -> dict[str, float]:
        from uasnav.sim.px4_params import ParamStore

        try:
            ParamStore(value)  # every name known, every value in PX4's range
        except ConfigError as error:
            raise ValueError(str(error)) from None
        return value

    @model_validator(mode="after")
    def _renderer_draws_the_scene(self) -> SimSpec:
        if self.scene == "3d" and self.renderer == "warp":
            raise ValueError(
                "sim.renderer 'warp' draws flat ground only (the exact ground homography) and ignores 3D "
                "geometry; with sim.scene '3d' use renderer auto, egl or tiny, or set sim.scene 'flat'"
            )
        return self

    @model_validator(mode="before")
    @classmethod
    def _removed_ports(cls, data: Any) -> Any:
        removed = [
            k for k in ("mavlink_port", "gcs_port", "camera_port") if isinstance(data, dict) and k in data
        ]
        if removed:
            raise ValueError(
                f"{', '.join('sim.' + key for key in removed)} no longer exist (they never took effect): "
                "a SITL mission picks free ports itself; to serve a separate agent, give the simulator its "
                "ports: python -m uasnav.missions.sim_process --api-port ... --stream-port ..."
            )
        return data


class FaultSpec(FrozenModel):
    """Faults injected into a run at mission times (seconds after take-off starts); null = none."""

    blank_camera_at_s: float | None = Field(default=None, ge=0.0)
    link_loss_at_s: float | None = Field(default=None, ge=0.0)
    wrong_recognition_rate: float = Field(
        default=0.0,
        ge=0.0,
        le=1.0,
        description="fraction of recognised frames answered with a neighbouring landmark (the right image "
        "offset from the wrong tile: aliasing), seeded by the mission's seed",
    )


class MissionSpec(FrozenModel):
    """A whole mission (see the module docstring)."""

    name: str = Field(min_length=1)
    description: str = ""
    world: str = Field(min_length=1, description="world preset name or world folder")
    world_overrides: dict[str, Any] = Field(
        default_factory=dict, description="changes to a preset, e.g. grid.rows"
    )
    reference_condition: str = "reference"
    condition: str | Perturbation = "summer-noon-clear"
    start: str
    goal: str
    altitude_m: float = Field(default=60.0, gt=5.0, le=500.0)
    cruise_speed_m_s: float = Field(default=5.0, gt=0.0, le=20.0)
    centering_gain_per_s: float = Field(default=0.5, gt=0.0, le=5.0)
    policy: PolicySpec = PolicySpec()
    vision: VisionSpec = VisionSpec()
    time_limit_s: float = Field(default=900.0, gt=0.0, le=36000.0)
    success_radius_m: float = Field(default=3.0, gt=0.0, le=100.0)
    arrival_radius_m: float = Field(default=2.0, gt=0.0, le=50.0, description="visual centring tolerance")
    failsafe: Failsafe = "land"
    faults: FaultSpec = FaultSpec()
    lost: LostSpec = LostSpec()
    safety: SafetySpec = SafetySpec()
    sim: SimSpec = SimSpec()
    seed: int = Field(default=0, ge=0)

    @field_validator("start", "goal")
    @classmethod
    def _landmark_id(cls, value: str) -> str:
        if parse_landmark_id(value) is None:
            raise ValueError(f"must be a landmark id of the form {LANDMARK_ID_FORM}, e.g. 'r9c0'")
        return value

    @field_validator("reference_condition")
    @classmethod
    def _known_reference(cls, value: str) -> str:
        if value not in CONDITIONS:
            raise ValueError(f"unknown condition; known: {', '.join(sorted(CONDITIONS))}")
        return value

    @field_validator("condition")
    @classmethod
    def _known_condition(cls, value: str | Perturbation) -> str | Perturbation:
        if isinstance(value, str) and value not in CONDITIONS:
            raise ValueError(f"unknown condition; known: {', '.join(sorted(CONDITIONS))}")
        return value

    @model_validator(mode="after")
    def _consistent(self) -> MissionSpec:
        if self.start == self.goal:
            raise ValueError(f"start and goal are the same landmark {self.start!r}; pick two different ones")
        if not self.safety.min_altitude_m <= self.altitude_m <= self.safety.max_altitude_m:
            raise ValueError(
                f"altitude_m {self.altitude_m} is outside the safety band "
                f"[{self.safety.min_altitude_m}, {self.safety.max_altitude_m}] m"
            )
        if self.cruise_speed_m_s > self.safety.max_speed_m_s:
            raise ValueError(
                f"cruise_speed_m_s {self.cruise_speed_m_s} exceeds safety.max_speed_m_s {self.safety.max_speed_m_s}"
            )
        return self

    @property
    def flight_condition(self) -> Perturbation:
        return CONDITIONS[self.condition] if isinstance(self.condition, str) else self.condition

    @property
    def condition_name(self) -> str:
        return self.condition if isinstance(self.condition, str) else self.condition.name


def catalog_names() -> list[str]:
    """Names of the missions shipped as package data."""
    folder = resources.files("uasnav.missions") / "catalog"
    return sorted(p.name[: -len(".yaml")] for p in folder.iterdir() if p.name.endswith(".yaml"))


def _catalog_path(name: str) -> Path | None:
    folder = resources.files("uasnav.missions") / "catalog"
    candidate = folder / f"{name}.yaml"
    return Path(str(candidate)) if candidate.is_file() else None


def load_mission(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> MissionSpec:
    """Read and validate a mission file, applying ``key.path=value`` overrides first."""
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(
            f"{path}: a mission file must be a mapping of keys to values, got {type(data).__name__}"
        )
    source = str(path) if not overrides else f"{path} (with overrides {', '.join(overrides)})"
    return validate_mapping(MissionSpec, apply_overrides(data, _renamed(overrides)), source=source)


def _renamed(overrides: list[str] | tuple[str, ...]) -> list[str]:
    """Overrides with renamed keys under their new names (``vision.backend`` -> ``vision.preset``)."""
    renamed = []
    for text in overrides:
        if text.strip().startswith("vision.backend="):
            _log.warning("mission key vision.backend is deprecated, call it vision.preset (%s)", text)
            text = "vision.preset=" + text.split("=", 1)[1]
        renamed.append(text)
    return renamed


def resolve_mission(name_or_path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> MissionSpec:
    """A catalog name (``residential-block``) or a path to a mission YAML file."""
    text = str(name_or_path)
    path = Path(text)
    if path.is_file():
        return load_mission(path, overrides)
    catalog = _catalog_path(text)
    if catalog is not None:
        return load_mission(catalog, overrides)
    raise ConfigError(
        f"mission {text!r} is neither a file nor a catalog mission; catalog: {', '.join(catalog_names())}"
    )


def mission_from_mapping(data: dict[str, Any], *, source: str = "<mission>") -> MissionSpec:
    return validate_mapping(MissionSpec, data, source=source)


__all__ = [
    "Failsafe",
    "FaultSpec",
    "LostSpec",
    "MissionMode",
    "MissionSpec",
    "PolicySpec",
    "SafetySpec",
    "SimSpec",
    "VisionSpec",
    "catalog_names",
    "load_mission",
    "mission_from_mapping",
    "resolve_mission",
]
