"""Scenes: short scripts that reproduce the seed papers.  Installed as ``warpballoon.scenes``."""

SCENES = ["bubble_inflation", "spherical_balloon", "catheter_free_inflation", "balloon_between_plates",
          "catheter_wrinkled_lumen"]
