"""uasnav: a software-in-the-loop multirotor simulator and a GPS-denied visual navigation agent.

Subpackages: ``world`` (mosaics, procedural worlds, landmark grids), ``sim`` (PyBullet vehicle,
PX4-like autopilot, MAVLink endpoint, camera), ``vision`` (landmark recognition by image
matching), ``agent`` (grid environment, DCQN policy, navigator, vehicle adapters) and
``missions`` (mission specs, runners, sweeps, reports).

Importing ``uasnav`` has no side effects: no logging configuration, no heavy imports.
"""

__version__ = "0.1.0"
__all__ = ["__version__"]
