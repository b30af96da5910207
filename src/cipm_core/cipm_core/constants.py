"""Constants of the simulated world that every part of cipm shares (one home for each).

Every default that means "gravity" or "the physics step" reads these, so a walk planned,
simulated and integrated with the defaults agrees on both.
"""

from typing import Final

GRAVITY: Final[float] = 9.81  # [m/s^2] magnitude, acting along -z (models, simulator, energy)
PHYSICS_DT: Final[float] = 0.002  # [s] the physics step; also the pattern's sample period
