"""Network port defaults, in one place: PX4 SITL's MAVLink ports and the camera stream's.

A PX4 vehicle sends from UDP 14580 to 14540 (the offboard API: MAVSDK ``udpin://0.0.0.0:14540``)
and from 18570 to 14550 (ground stations: QGroundControl, MAVProxy); see
``reference/mavlink-vehicle.md``. The simulator, ``python -m uasnav.missions.sim_process``,
``uasnav fly`` and the Docker images all take their defaults from here. Everything binds to
loopback unless told otherwise.
"""

from __future__ import annotations

#: where MAVSDK (or any offboard API client) listens; the vehicle sends here first
API_CLIENT_PORT = 14540
#: the vehicle's own port of the API link
API_VEHICLE_PORT = 14580
#: where ground stations (QGroundControl, MAVProxy) listen
GCS_CLIENT_PORT = 14550
#: the vehicle's own port of the ground-station link
GCS_VEHICLE_PORT = 18570
#: the simulator's camera stream (MJPEG over HTTP: ``http://127.0.0.1:8080/stream.mjpg``)
CAMERA_STREAM_PORT = 8080
#: the address servers bind and clients reach by default
LOOPBACK = "127.0.0.1"

__all__ = [
    "API_CLIENT_PORT",
    "API_VEHICLE_PORT",
    "CAMERA_STREAM_PORT",
    "GCS_CLIENT_PORT",
    "GCS_VEHICLE_PORT",
    "LOOPBACK",
]
