"""The scene registry and protocol: built-in and registered scenes, and what a scene must define."""

import subprocess
import sys
import types
from importlib.metadata import EntryPoint

import pytest

import warpballoon.scenes as scenes
from warpballoon.protocol import IDENTIFICATION, REQUIRED, Scene, check_scene, hooks


def fake_scene(**extra):
    m = types.ModuleType("fake_scene")
    m.NAME, m.DESCRIPTION, m.PARAMETERS = "fake", "a scene for the tests", []
    m.check = lambda p: None
    m.run = lambda p, out, progress=True: {}
    for k, v in extra.items():
        setattr(m, k, v)
    return m


def test_every_builtin_scene_follows_the_protocol():
    for name in scenes.BUILTIN:
        scene = scenes.load_scene(name)
        assert isinstance(scene, Scene) and scene.NAME == name


def test_unknown_scene_names_the_available_ones():
    with pytest.raises(ValueError, match="unknown scene 'bubble'.*bubble_inflation"):
        scenes.load_scene("bubble")


def test_a_registered_scene_is_found(monkeypatch):
    module = fake_scene()
    monkeypatch.setitem(sys.modules, "fake_scene", module)
    ep = EntryPoint("fake", "fake_scene", scenes.ENTRY_POINT_GROUP)
    monkeypatch.setattr(scenes, "entry_points", lambda group: [ep] if group == scenes.ENTRY_POINT_GROUP else [])
    assert scenes.names()[-1] == "fake"
    assert scenes.load_scene("fake") is module


def test_a_registered_name_does_not_replace_a_builtin(monkeypatch):
    ep = EntryPoint("spherical_balloon", "fake_scene", scenes.ENTRY_POINT_GROUP)
    monkeypatch.setattr(scenes, "entry_points", lambda group: [ep])
    assert scenes.available()["spherical_balloon"] == "warpballoon.scenes.spherical_balloon"


@pytest.mark.parametrize("missing", REQUIRED)
def test_a_scene_without_a_required_attribute_is_refused(missing):
    m = fake_scene()
    delattr(m, missing)
    with pytest.raises(TypeError, match=f"lacks {missing}"):
        check_scene(m)


def test_hooks_must_be_callable_and_identification_complete():
    with pytest.raises(TypeError, match="size_estimate must be callable"):
        check_scene(fake_scene(size_estimate=3))
    with pytest.raises(TypeError, match="identification needs all of"):
        check_scene(fake_scene(FIT_PARAMETERS={"c10": lambda p: (0, 1)}))
    full = fake_scene(**{n: (lambda *a: None) for n in IDENTIFICATION})
    check_scene(full)
    assert hooks(full) == list(IDENTIFICATION)


def test_python_m_lists_the_scenes_with_their_hooks():
    out = subprocess.run([sys.executable, "-m", "warpballoon.scenes"], capture_output=True, text=True, check=True).stdout
    for name in scenes.BUILTIN:
        assert f"{name} (warpballoon.scenes.{name})" in out
    assert "hooks: kernels, size_estimate, build, sweep_report, FIT_PARAMETERS" in out


def test_list_into_a_closed_pipe_ends_quietly():
    r = subprocess.run("warpballoon list | head -1", shell=True, capture_output=True, text=True)
    assert r.stdout.startswith("bubble_inflation:") and "Traceback" not in r.stderr and "Broken" not in r.stderr
