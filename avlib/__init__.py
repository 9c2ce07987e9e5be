"""avlib: policy-gradient deep RL benchmarks on high-fidelity autonomous-driving simulators.

Importing the package registers the Gymnasium environments ``avlib/VistaLaneObstacle-v0``,
``avlib/VistaLane-v0`` and ``avlib/RacecarLane-v0``.
"""

from avlib.envs import register_envs

__version__ = "0.1.0"

register_envs()
