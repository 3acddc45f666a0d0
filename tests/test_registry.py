"""The registries (encoders, backbones, envs, methods, networks) are one :class:`Registry`: an
unknown name lists the choices and suggests the nearest, a taken name is refused."""

from __future__ import annotations

import pytest

import backbones
import encoders
import envs
from ablate import methods
from ablate.registry import DuplicateNameError, Registry, UnknownNameError
from backbones.networks import NETWORKS, make_network

# registry, its kind, a misspelt name, the name it suggests, the public make of that name
REGISTRIES = {
    "encoders": (encoders.ENCODERS, "encoder", "gcm", "gcn", lambda name: encoders.make(name)),
    "backbones": (backbones.BACKBONES, "backbone", "flw", "flow", lambda name: backbones.make(name)),
    "envs": (envs.ENVS, "env", "linaer", "linear", lambda name: envs.make(name)),
    "methods": (methods.METHODS, "method", "gard", "grad", lambda name: methods.make(name, envs.make("linear"))),
    "networks": (NETWORKS, "network", "unnet", "unet", lambda name: make_network(name, 2, 16, 6, 8)),
}
PUBLIC_REGISTER = {"encoders": encoders.register, "backbones": backbones.register, "envs": envs.register,
                   "methods": methods.register, "networks": NETWORKS.register}


@pytest.mark.parametrize("which", sorted(REGISTRIES))
def test_an_unknown_name_lists_the_choices_and_suggests_the_nearest(which: str) -> None:
    registry, kind, wrong, near, make = REGISTRIES[which]
    assert isinstance(registry, Registry) and registry.kind == kind and near in registry
    expected = f"unknown {kind} {wrong!r}; choose one of {', '.join(sorted(registry))} (did you mean {near!r}?)"
    for look_up in (make, registry.__getitem__, registry.make):
        with pytest.raises(UnknownNameError) as err:
            look_up(wrong)
        assert str(err.value) == expected
        assert isinstance(err.value, ValueError) and isinstance(err.value, KeyError)
        assert (err.value.choices, err.value.suggestion) == (sorted(registry), near)
    assert registry.get(wrong) is None and wrong not in registry  # still a dict


@pytest.mark.parametrize("which", sorted(REGISTRIES))
def test_registering_a_taken_name_is_refused(which: str) -> None:
    registry, kind, *_ = REGISTRIES[which]
    before = dict(registry)
    taken = sorted(registry)[0]
    impostor = type("Impostor", (), {"name": taken})
    with pytest.raises(DuplicateNameError, match=f"{kind} name {taken!r} is already taken by"):
        PUBLIC_REGISTER[which](impostor)
    with pytest.raises(DuplicateNameError, match="already taken"):
        registry.register(impostor, name=taken)
    assert registry.register(registry[taken], name=taken) is registry[taken]  # the same entry again: a no-op
    assert dict(registry) == before


def test_register_by_name_attribute_or_explicit_name() -> None:
    shapes: Registry[type] = Registry("shape")

    @shapes.register
    class Square:
        name = "square"

    @shapes.register(name="disc")
    class Circle:
        pass

    shapes.register(lambda r: ("ring", r), name="ring")
    assert sorted(shapes) == ["disc", "ring", "square"] and shapes["square"] is Square and shapes["disc"] is Circle
    assert shapes.make("ring", 2) == ("ring", 2) and isinstance(shapes.make("square"), Square)
    with pytest.raises(TypeError, match="needs a name"):
        shapes.register(type("Nameless", (), {}))
    with pytest.raises(UnknownNameError, match=r"^unknown shape 'hexagon'; choose one of disc, ring, square$"):
        shapes["hexagon"]  # nothing near: no suggestion
    with pytest.raises(UnknownNameError, match=r"unknown shape 'x'; choose one of \(none\)"):
        Registry("shape")["x"]


def test_a_registry_enforces_its_base_class_and_rule() -> None:
    class Base:
        pass

    def lower_case(name: str, obj) -> None:
        if name != name.lower():
            raise ValueError(f"{name!r} is not lower case")

    things: Registry[type[Base]] = Registry("thing", base=Base, check=lower_case)
    with pytest.raises(TypeError, match="thing 'a': .* is not a subclass of .*Base"):
        things.register(type("A", (), {"name": "a"}))
    with pytest.raises(ValueError, match="'B' is not lower case"):
        things.register(type("B", (Base,), {"name": "B"}))
    assert things.register(type("C", (Base,), {"name": "c"})).name == "c" and list(things) == ["c"]
