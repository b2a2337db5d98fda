"""ctma.registry.registered: the lookup of what is registered so far, which imports no plugin and calls no entry."""

from __future__ import annotations

from typing import NoReturn

import pytest

from ctma import registry

NAMESPACE = "test-lookup"


@pytest.fixture(autouse=True)
def _own_tables(monkeypatch: pytest.MonkeyPatch) -> None:
    """Entries and declared plugins registered here stay here (copies of the tables, restored after each test)."""
    monkeypatch.setitem(registry._REGISTRY, NAMESPACE, {})
    monkeypatch.setattr(registry, "_PLUGIN_MODULES", list(registry._PLUGIN_MODULES))
    monkeypatch.setattr(registry, "_LOADED", set(registry._LOADED))


def _never_called() -> NoReturn:
    raise AssertionError("the lookup called the entry point")


def test_registered_returns_the_stored_spec() -> None:
    stored = registry.register(NAMESPACE, "known", _never_called, description="a test entry", size=3)

    found = registry.registered(NAMESPACE, "known")

    assert found is stored
    assert (found.namespace, found.id, found.kwargs, found.description) == (
        NAMESPACE,
        "known",
        {"size": 3},
        "a test entry",
    )


def test_registered_is_none_for_an_unknown_id_or_namespace() -> None:
    registry.register(NAMESPACE, "known", _never_called)

    assert registry.registered(NAMESPACE, "unknown") is None
    assert registry.registered("test-no-such-namespace", "known") is None


def test_registered_sees_a_replaced_entry() -> None:
    registry.register(NAMESPACE, "known", _never_called, size=1)
    replacement = registry.register(NAMESPACE, "known", _never_called, override=True, size=2)

    assert registry.registered(NAMESPACE, "known") is replacement


def test_registered_imports_no_declared_plugin() -> None:
    # A declared plugin module that does not exist: any lookup that imports the plugins fails on it.
    registry.add_plugin_modules("ctma_test_lookup_no_such_module")
    stored = registry.register(NAMESPACE, "known", _never_called)

    assert registry.registered(NAMESPACE, "known") is stored
    assert registry.registered(NAMESPACE, "unknown") is None
    assert "ctma_test_lookup_no_such_module" not in registry._LOADED
    # spec() is the lookup that imports the plugins: it reaches the missing module, which registered() never did.
    with pytest.raises(ModuleNotFoundError, match="ctma_test_lookup_no_such_module"):
        registry.spec(NAMESPACE, "known")


@pytest.mark.parametrize(
    ("register", "argument"),
    [
        (lambda names: registry.register_demo("d", lambda: "demo.yaml", game="g", showcase=names), "showcase"),
        (lambda names: registry.register_reproduction("r", print, game="g", experiments=names), "experiments"),
    ],
)
def test_a_bare_string_for_a_list_of_names_is_refused_not_split_into_letters(register, argument: str) -> None:
    with pytest.raises(TypeError, match=rf"^(demo 'd'|reproduction 'r'): {argument} must be a list of names, "
                       r"e\.g\. \['team-a'\], not the string 'team-a'$"):
        register("team-a")
    with pytest.raises(TypeError, match=f"{argument} must be a list of non-empty strings"):
        register(["team-a", ""])
    assert registry.registered(registry.DEMO, "d") is None and registry.registered(registry.REPRODUCTION, "r") is None
