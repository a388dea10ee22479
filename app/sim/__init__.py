"""Simulated services: the world of a scene behind a camera, a robot and devices.

``await start_sim(cell, scene)`` serves them on loopback; ``kilobot sim`` runs them
as their own process. ``docs/services.md`` documents the protocol and the methods.
"""

from app.sim.scene import Scene, default_scene, list_scenes, load_scene
from app.sim.server import ServiceHost, SimHandle, start_sim
from app.sim.world import SpawnError, World

__all__ = [
    "Scene", "ServiceHost", "SimHandle", "SpawnError", "World", "default_scene", "list_scenes",
    "load_scene", "start_sim",
]
