"""warpballoon: inflated thin hyperelastic membranes with Warp kernels.  SI units throughout."""

import warp as wp

# Warp's start-up and module-load messages would mix with our JSON and CSV output on stdout.
wp.config.log_level = wp.LOG_WARNING

__version__ = "0.1.0"
