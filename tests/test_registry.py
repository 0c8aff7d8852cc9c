import dataclasses

import pytest
from omegaconf import OmegaConf

from forcelfd import registry
from forcelfd.errors import ConfigError, DuplicatePluginError, PluginNotFoundError
from forcelfd.params import param


@pytest.fixture
def kind():
    """A private plugin kind, emptied after the test."""
    yield "testkind"
    for name in registry.names("testkind"):
        registry.unregister("testkind", name)


def test_register_dataclass_and_build(kind):
    @registry.register(kind, "doubler")
    @dataclasses.dataclass
    class Doubler:
        """Doubles the force.

        More text that is not the description.
        """
        gain: float = param(2.0, gt=0)

    obj = registry.build(kind, OmegaConf.create({"name": "doubler", "gain": 3}))
    assert isinstance(obj, Doubler) and obj.gain == 3.0
    spec = registry.get(kind, "doubler")
    assert spec.description == "Doubles the force."
    assert spec.source == "built-in"
    assert [p.name for p in spec.parameters()] == ["gain"]
    assert "doubler" in registry.names(kind) and kind in registry.kinds()


def test_register_factory_with_params_schema(kind):
    @dataclasses.dataclass
    class P:
        n: int = param(3, ge=1)

    @registry.register(kind, "factory", params=P)
    def make(p: P):
        """Makes a list."""
        return [0] * p.n

    assert registry.build(kind, {"name": "factory", "n": 2}) == [0, 0]
    with pytest.raises(ConfigError, match=r"testkind\.n: got 0, expected a value in \[1, inf\)"):
        registry.build(kind, {"name": "factory", "n": 0})


def test_duplicate_name_fails_naming_both(kind):
    @registry.register(kind, "dup")
    class A:
        pass

    with pytest.raises(DuplicatePluginError, match=r"registered twice: by .*A .* and by .*B"):
        @registry.register(kind, "dup")
        class B:
            pass


def test_unknown_name_lists_known_and_suggests(kind):
    @registry.register(kind, "nail_gls")
    class N:
        pass

    with pytest.raises(PluginNotFoundError, match=r"unknown testkind plugin 'nail_gsl'\. Did you mean 'nail_gls'\? "
                                                  r"Known testkind plugins: nail_gls\."):
        registry.get(kind, "nail_gsl")


def test_validation_messages(kind):
    @registry.register(kind, "cup")
    @dataclasses.dataclass
    class Cup:
        mass_kg: float = param(0.2, gt=0, unit="kg")

    with pytest.raises(ConfigError, match=r"sensor\.mas_kg: unknown parameter\. Did you mean 'mass_kg'\?"):
        registry.build(kind, {"name": "cup", "mas_kg": 1}, path="sensor")
    with pytest.raises(ConfigError, match=r"testkind\.mass_kg: got -1\.0 kg, expected a value in \(0, inf\) kg"):
        registry.build(kind, {"name": "cup", "mass_kg": -1})
    with pytest.raises(ConfigError, match="expected a config node with a 'name' key"):
        registry.build(kind, {"mass_kg": 1})


def test_plugin_without_params_rejects_parameters(kind):
    @registry.register(kind, "plain")
    class Plain:
        """No parameters."""

    assert isinstance(registry.build(kind, {"name": "plain"}), Plain)
    with pytest.raises(ConfigError, match="takes no parameters"):
        registry.build(kind, {"name": "plain", "x": 1})


def test_bad_registration_arguments():
    with pytest.raises(ValueError, match="kind"):
        registry.register("not a kind", "x")
    with pytest.raises(ValueError, match="name"):
        registry.register("sensor", "")
