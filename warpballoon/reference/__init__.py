"""Analytic and ODE reference solutions, independent of the simulator (numpy/scipy only)."""

from .clamped_disk import ClampedDisk, DiskSolution
from .closed_form import (cylinder_hoop_stretch, cylinder_pressure, sphere_limit_point, sphere_pressure,
                          sphere_volume)
from .meridian import MeridianPlates, MeridianSolution
from .ogden import MembraneEnergy
from .plates import PlatesProblem, PlatesSolution, constant_pressure_reach, describe_constant_pressure
from .stick_slip import PlatesReferences, StickSlipPlates, StickSlipSolution, reference_kind

__all__ = ["ClampedDisk", "DiskSolution", "MembraneEnergy", "MeridianPlates", "MeridianSolution", "PlatesProblem", "PlatesReferences", "PlatesSolution",
           "StickSlipPlates", "StickSlipSolution", "constant_pressure_reach", "cylinder_hoop_stretch",
           "cylinder_pressure", "describe_constant_pressure", "reference_kind", "sphere_limit_point",
           "sphere_pressure", "sphere_volume"]
