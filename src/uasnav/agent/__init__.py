"""The agent side: grid environment, DCQN policy, navigator, vehicle adapters, frame sources."""
