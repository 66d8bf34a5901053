"""warpballoon: inflated thin hyperelastic membranes with Warp kernels.  SI units throughout."""

import warp as wp

wp.config.quiet = True

__version__ = "0.1.0"
