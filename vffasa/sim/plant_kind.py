"""Which plant a run steps: the controller's own reduced model, or MuJoCo's full body."""

from __future__ import annotations

from vffasa.option import Option

__all__ = ["PlantKind"]


class PlantKind(Option):
    """Plant: the rigid reduced model on point feet, or MuJoCo with legs and soft contacts.

    * ``rigid``: :class:`vffasa.sim.plant.RigidPlant` — Pinocchio's ABA of the base and torso,
      legs locked and lumped, feet as ideal point anchors (:func:`vffasa.sim.simulate`).
    * ``mujoco``: :class:`vffasa.sim.mujoco_plant.MuJoCoPlant` — the whole URDF with its legs,
      joint torques, MuJoCo's contacts (:func:`vffasa.sim.mujoco_loop.simulate_mujoco`).
    """

    RIGID = "rigid"
    MUJOCO = "mujoco"
