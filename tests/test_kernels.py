"""How warpballoon's Warp kernels are compiled (warpballoon.kernels): without adjoints, and
the modules a run needs loaded before its clock starts."""

import importlib
import json
import pkgutil

import pytest
import warp as wp

import warpballoon
from warpballoon import kernels
from warpballoon.scene import execute, resolve

# the modules that held kernels when this test was written: the walk below must find them
KNOWN = {"warpballoon.bending", "warpballoon.colliders", "warpballoon.contact", "warpballoon.loads",
         "warpballoon.membrane", "warpballoon.model", "warpballoon.solid", "warpballoon.springs",
         "warpballoon.solvers.dynamics", "warpballoon.solvers.fire"}


def all_kernels() -> dict:
    """Every Warp kernel defined in a warpballoon module (scenes included), by qualified name."""
    found = {}
    packages = [warpballoon, importlib.import_module("warpballoon.scenes")]
    for pkg in packages:
        for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
            module = importlib.import_module(info.name)
            for name, obj in vars(module).items():
                if isinstance(obj, wp.Kernel) and obj.func.__module__ == info.name:
                    found[f"{info.name}.{name}"] = obj
    return found


def test_every_kernel_is_compiled_without_adjoints():
    found = all_kernels()
    assert {name.rsplit(".", 1)[0] for name in found} >= KNOWN
    with_adjoints = [name for name, k in found.items() if (k.module.options | k.options)["enable_backward"]]
    assert with_adjoints == []


def test_a_users_own_warp_code_keeps_its_adjoints():
    assert wp.config.enable_backward is True
    assert wp.get_module_options(__name__)["enable_backward"] is True


def test_a_loaded_module_has_no_backward_entry_point():
    """What the options promise, in the compiled module itself."""
    from warpballoon.model import project_kernel

    wp.load_module(project_kernel.module, device=wp.get_device())
    loaded = list(project_kernel.module.execs.values())
    assert loaded and all(e.get_kernel_hooks(project_kernel).backward is None for e in loaded)


def _warp_modules() -> list:
    return kernels.modules_of(all_kernels().values())


@pytest.mark.parametrize("scene, sets", [
    ("spherical_balloon", {"n": 4, "steps": 2}),
    ("spherical_balloon", {"n": 4, "steps": 2, "solver": "fire"}),
    ("catheter_free_inflation", {"n_theta": 8, "n_z": 1, "steps": 2, "thicknesses": (1e-6,)}),
    ("balloon_between_plates", {"n": 8, "steps": 2, "reference": False}),
    ("balloon_between_plates", {"n": 8, "steps": 2, "reference": False, "friction": (0.3,), "bending": True}),
    ("catheter_wrinkled_lumen", {"n_theta": 16, "max_pressure": 2000.0, "fine_step": 200.0, "render_at": ()}),
    ("catheter_wrinkled_lumen", {"n_theta": 16, "max_pressure": 2000.0, "fine_step": 200.0, "render_at": (),
                                 "tissue": "compliant"}),
], ids=lambda s: s if isinstance(s, str) else "_".join(map(str, s.values())))
def test_the_quasi_static_scenes_name_exactly_the_modules_their_runs_load(tmp_path, scene, sets):
    module = importlib.import_module(f"warpballoon.scenes.{scene}")
    p = resolve(module.PARAMETERS, {"vtu": False, **sets})
    module.check(p)
    modules = _warp_modules()
    for m in modules:
        m.unload()
    module.run(p, tmp_path, progress=False)
    assert {m.name for m in modules if m.execs} == {m.name for m in kernels.modules_of(module.kernels(p))}


@pytest.mark.parametrize("sets", [
    {"control": "volume"},
    {"control": "volume", "solver": "fire", "steps": 2},
    {"control": "pressure_history", "duration": 0.01},
    {"control": "flow", "duration": 0.01},
], ids=lambda s: "_".join(map(str, s.values())))
def test_bubble_names_exactly_the_modules_its_run_loads(tmp_path, sets):
    """A module the scene forgets is compiled inside the run's clock; one it names in excess
    is compiled for nothing.  The run starts with every warpballoon module unloaded and
    without the preload, so what it loads is what it needs."""
    bubble = importlib.import_module("warpballoon.scenes.bubble_inflation")
    p = resolve(bubble.PARAMETERS, {"n_rings": 3, "c10": (115590.0,), "vtu": False, **sets})
    bubble.check(p)
    modules = _warp_modules()
    for m in modules:
        m.unload()
    bubble.run(p, tmp_path, progress=False)
    loaded = {m.name for m in modules if m.execs}
    assert loaded == {m.name for m in kernels.modules_of(bubble.kernels(p))}


def test_the_modules_are_loaded_before_the_run_starts_and_the_load_is_recorded(tmp_path, monkeypatch):
    bubble = importlib.import_module("warpballoon.scenes.bubble_inflation")
    for m in _warp_modules():
        m.unload()
    at_start = []
    real = bubble.run

    def run(p, out, progress=True):
        at_start.extend(m.name for m in kernels.modules_of(bubble.kernels(p)) if not m.execs)
        return real(p, out, progress)

    monkeypatch.setattr(bubble, "run", run)
    s = execute(bubble, {"n_rings": 3, "steps": 2, "c10": "115590", "vtu": False}, tmp_path / "run", progress=False)
    assert at_start == []  # nothing left to compile inside the run's clock
    saved = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert isinstance(saved["kernel_compile_s"], float) and saved["kernel_compile_s"] == s["kernel_compile_s"]


@pytest.mark.slow
def test_the_continuum_catheter_loads_what_it_names(tmp_path):
    """The continuum tissue names its kernels; only FIRE's rescue (for a contact node
    chattering between two lumen segments) may load beyond them, inside the clock."""
    module = importlib.import_module("warpballoon.scenes.catheter_wrinkled_lumen")
    p = resolve(module.PARAMETERS, {"n_theta": 16, "max_pressure": 2000.0, "fine_step": 200.0, "render_at": (),
                                    "tissue": "continuum", "vtu": False})
    module.check(p)
    modules = _warp_modules()
    for m in modules:
        m.unload()
    module.run(p, tmp_path, progress=False)
    named = {m.name for m in kernels.modules_of(module.kernels(p))}
    loaded = {m.name for m in modules if m.execs}
    assert named <= loaded and loaded - named <= {"warpballoon.solvers.fire"}, (named, loaded)
