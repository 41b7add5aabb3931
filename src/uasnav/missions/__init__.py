"""Missions: YAML specs, the plan they resolve to, one mission flow on three backends (lockstep,
SITL, a real vehicle), sweeps (local | Ray) and results folders.

The only package that imports both the simulator and the agent's link: it assembles them.
"""
