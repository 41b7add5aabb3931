"""Missions: YAML specs, runners (sitl | lockstep), sweeps (local | Ray), reports."""
