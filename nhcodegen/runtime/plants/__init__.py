"""The plants a controller runs against: the model's own reduced dynamics (``model``) and a MuJoCo
physics model of the robot (``mujoco``), behind one interface (base.Plant); ``make_plant`` builds the
one a scenario's ``[plant]`` table asks for."""

from nhcodegen.runtime.plants.base import Plant, make_plant
from nhcodegen.runtime.plants.table import PLANT_KINDS, PlantSpec, plant_spec

__all__ = ["PLANT_KINDS", "Plant", "PlantSpec", "make_plant", "plant_spec"]
