"""The one place a simulator backend is built from its settings: :func:`make_backend`.

The sim bridge node, the offline pipeline and the closed-loop runner all build their
:class:`~cipm_sim_bridge.backend.Backend` here, so that ``SimulationConfig.engine`` (the ROS
parameter ``engine`` of the bridge, ``cipm_walk --engine``) means the same everywhere. MuJoCo
is imported only when it is asked for (about 0.3 s), so a PyBullet run does not pay for it.
"""

from __future__ import annotations

from dataclasses import replace

from cipm_core.errors import ParameterError
from cipm_sim_bridge.backend import ENGINES, Backend, SimulationConfig
from cipm_sim_bridge.pybullet_backend import PyBulletBackend


def make_backend(config: SimulationConfig | None = None, engine: str | None = None) -> Backend:
    """A new backend of the engine ``config.engine`` (or ``engine``), configured by ``config``.

    Args:
        config: Simulator settings; None for the defaults.
        engine: Overrides ``config.engine`` when given (one of :data:`ENGINES`).

    Returns:
        A :class:`~cipm_sim_bridge.pybullet_backend.PyBulletBackend` for ``"pybullet"``, a
        :class:`~cipm_sim_bridge.mujoco_backend.MujocoBackend` for ``"mujoco"``; the caller
        closes it.

    Raises:
        ParameterError: An engine that is not one of :data:`ENGINES`.
        SimulationError: The backend cannot be built.
    """
    settings = config if config is not None else SimulationConfig()
    if engine is not None and engine != settings.engine:
        if engine not in ENGINES:
            raise ParameterError(
                f"engine {engine!r} is not a simulator of this project; allowed:"
                f" {', '.join(ENGINES)}"
            )
        settings = replace(settings, engine=engine)
    if settings.engine == "mujoco":
        from cipm_sim_bridge.mujoco_backend import MujocoBackend

        return MujocoBackend(settings)
    return PyBulletBackend(settings)
