"""The link to a vehicle, seen from the agent: the :class:`~uasnav.link.vehicle.Vehicle` protocol,
its MAVSDK adapter and camera frame sources.

This is what flies a real drone, so it imports neither the simulator nor gymnasium nor torch
(``tests/test_architecture.py`` checks it). The in-process adapter for lockstep runs,
:class:`~uasnav.missions.sim_vehicle.SimVehicle`, lives in :mod:`uasnav.missions`, the only
package that may import both the simulator and this one.
"""
