"""Simulator of the paper's experiments: plant, noise, scenarios, run logs and the closed loop."""

from vffasa.sim import scenarios
from vffasa.sim.log import Run
from vffasa.sim.noise import NOISE_LEVELS, NoiseModel, VelocityFilter
from vffasa.sim.plant import ExternalForce, Plant, PlantStep
from vffasa.sim.scenarios import SCENARIOS, Scenario, make_scenario
from vffasa.sim.simulate import simulate

__all__ = [
    "NOISE_LEVELS",
    "SCENARIOS",
    "ExternalForce",
    "NoiseModel",
    "Plant",
    "PlantStep",
    "Run",
    "Scenario",
    "VelocityFilter",
    "make_scenario",
    "scenarios",
    "simulate",
]
