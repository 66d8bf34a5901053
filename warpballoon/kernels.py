"""How warpballoon's Warp kernels are compiled, and the loading of a run's kernels before
its clock starts.

Nothing in warpballoon differentiates through its kernels (there is no ``wp.Tape``), so
every kernel module sets :data:`FORWARD_ONLY`: Warp then compiles no adjoints, which were
most of the compile time (the README demo's kernels from an empty cache, 2 cores: about
17 s with adjoints, 5 s without).  It is set per module, not in ``wp.config``, so that a
user's own Warp code keeps Warp's default and can still be differentiated.

Warp compiles a whole module when one of its kernels first runs.  The closed-form Hessian
kernels, which only Newton needs, are each a module of their own (``module="unique"``):
an explicit run compiles its kernels in about 3.6 s instead of 6 s, at the price of about
0.4 s for a Newton run, which compiles the membrane's material functions twice.

A scene may name the kernels a run launches with ``kernels(params)`` (a pressurised
membrane's: :func:`warpballoon.setups.inflation`): :func:`preload`, called by
:func:`warpballoon.scene.execute` before the run's clock starts, compiles (or loads from
the kernel cache) their modules, so the times a run reports are the simulation's alone.
"""

from __future__ import annotations

import os
import time

import warp as wp

FORWARD_ONLY = {"enable_backward": False}


def modules_of(kernels) -> list:
    """The Warp modules of ``kernels``, each once, in order."""
    return list(dict.fromkeys(k.module for k in kernels))


def preload(scene, params: dict) -> dict:
    """Load the modules of ``scene.kernels(params)`` on Warp's default device (where the
    scenes' models launch), compiling those the kernel cache lacks; returns
    ``{"kernel_compile_s": seconds}``, or ``{}`` for a scene that names no kernels."""
    named = getattr(scene, "kernels", None)
    if named is None:
        return {}
    t = time.perf_counter()
    # two at a time: each worker builds its own precompiled header (about 2.5 s), which a second
    # core repays when the membrane's Hessian compiles beside the rest (the README demo's
    # modules from an empty cache on 2 cores: 5.1 s instead of 5.7 s); more find nothing to do
    wp.force_load(device=wp.get_device(), modules=modules_of(named(params)), max_workers=min(2, os.cpu_count() or 1))
    return {"kernel_compile_s": time.perf_counter() - t}

