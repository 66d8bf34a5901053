"""Analytic and ODE reference solutions, independent of the simulator (numpy/scipy only)."""

from .clamped_disk import ClampedDisk, DiskSolution
from .closed_form import (cylinder_hoop_stretch, cylinder_pressure, sphere_limit_point, sphere_pressure,
                          sphere_volume)
from .ogden import MembraneEnergy
from .plates import PlatesProblem, PlatesSolution
from .stick_slip import StickSlipPlates, StickSlipSolution

__all__ = ["ClampedDisk", "DiskSolution", "MembraneEnergy", "PlatesProblem", "PlatesSolution", "StickSlipPlates", "StickSlipSolution", "cylinder_hoop_stretch", "cylinder_pressure",
           "sphere_limit_point", "sphere_pressure", "sphere_volume"]
