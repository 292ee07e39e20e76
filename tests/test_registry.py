"""The registry: decorator registration, entry-point discovery, clear errors."""

from importlib.metadata import EntryPoint

import pytest

from peach.errors import PluginError
from peach.registry import AGGREGATORS, AUX_LOSSES, ENCODERS, SCENES, SIMULATORS, Registry


def test_decorator_registration_and_lookup():
    reg = Registry("widget", "peach.test_widgets")

    @reg.register("a")
    class A:
        pass

    assert reg.get("a") is A
    assert A.registered_name == "a"
    assert reg.names() == ["a"]
    assert reg.build("a").__class__ is A


def test_collision_names_both_modules():
    reg = Registry("widget", "peach.test_widgets")

    class A:
        pass

    class B:
        pass

    reg.register("x")(A)
    with pytest.raises(PluginError) as e:
        reg.register("x")(B)
    msg = str(e.value)
    assert "test_registry.test_collision_names_both_modules.<locals>.A" in msg
    assert "test_registry.test_collision_names_both_modules.<locals>.B" in msg


def test_unknown_name_lists_available():
    with pytest.raises(PluginError) as e:
        SCENES.get("no_such_scene")
    assert "deforming_block" in str(e.value) and "no_such_scene" in str(e.value)


def test_broken_plugin_names_plugin_and_package():
    reg = Registry("encoder", "peach.test_widgets")
    reg._entry_points = {
        "broken": EntryPoint("broken", "peach_no_such_module.enc:Enc", "peach.test_widgets")
    }
    with pytest.raises(PluginError) as e:
        reg.get("broken")
    msg = str(e.value)
    assert "'broken'" in msg and "peach_no_such_module.enc:Enc" in msg
    assert "ModuleNotFoundError" in msg


def test_entry_point_collision_across_packages():
    reg = Registry("encoder", "peach.test_widgets")
    reg._entry_points = None
    eps = [EntryPoint("dup", "pkg_a.m:A", "g"), EntryPoint("dup", "pkg_b.m:B", "g")]
    import peach.registry as r

    orig = r.entry_points
    r.entry_points = lambda group: eps
    try:
        with pytest.raises(PluginError) as e:
            reg.names()
    finally:
        r.entry_points = orig
    assert "pkg_a.m:A" in str(e.value) and "pkg_b.m:B" in str(e.value)


@pytest.mark.parametrize(
    "registry,expected",
    [
        (SCENES, {"deforming_block"}),
        (ENCODERS, {"peach", "none"}),
        (AGGREGATORS, {"softmax", "mean", "max"}),
        (SIMULATORS, {"mango"}),
        (AUX_LOSSES, {"param", "sdf"}),
    ],
)
def test_builtin_plugins_come_from_entry_points(registry, expected):
    assert expected <= set(registry.names())
    for name in expected:
        cls = registry.get(name)
        assert cls.__module__.startswith("peach_plugins."), "built-ins live in plugins/"
