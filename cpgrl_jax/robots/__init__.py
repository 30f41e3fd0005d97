"""Robot registry: ``get_robot("go1")`` / ``get_robot("a1")``."""

from cpgrl_jax.robots.a1 import A1
from cpgrl_jax.robots.go1 import GO1
from cpgrl_jax.robots.spec import LEG_FRONT, LEG_NAMES, LEG_SIDE, RobotSpec

ROBOTS: dict[str, RobotSpec] = {GO1.name: GO1, A1.name: A1}


def get_robot(name: str) -> RobotSpec:
    """Returns the RobotSpec registered under ``name``.

    Raises:
      ValueError: if ``name`` is not a known robot.
    """
    try:
        return ROBOTS[name]
    except KeyError:
        raise ValueError(f"unknown robot {name!r}; choose one of {sorted(ROBOTS)}") from None


__all__ = ["A1", "GO1", "LEG_FRONT", "LEG_NAMES", "LEG_SIDE", "ROBOTS", "RobotSpec", "get_robot"]
