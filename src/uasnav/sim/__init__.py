"""The vehicle side: PyBullet quadrotor, PX4-like autopilot, MAVLink endpoint, downward camera."""
