"""Potential fields of Ge & Cui (2000) for path planning: attractive (m = 1, 2), classic repulsive and
the new repulsive potential, for circles (points) and walls, with their forces -grad U."""

from nhcodegen.potentials.kappa_condition import condition_files
from nhcodegen.potentials.potential_module import potential_module

module = potential_module()
extra_files = condition_files
