"""Which driver runs which protocol: the one table the run loop and the approach path use."""
from __future__ import annotations

from ..model.scene import Scene
from .dynamic import DynamicDriver

DRIVERS = {"dynamic": DynamicDriver}


def driver_for(scene: Scene) -> type:
    """The Driver class of ``scene``'s protocol."""
    return DRIVERS[scene.protocol.protocol]
