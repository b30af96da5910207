"""cipm_core.gait's public names load on first use, each the object of its own module."""

from __future__ import annotations

import importlib

import pytest

import cipm_core.gait as gait


def test_every_public_name_is_its_modules_object() -> None:
    """``__all__`` is the lazily loaded names, and each is the defining module's object."""
    sources = vars(gait)["_SOURCES"]
    assert sorted(gait.__all__) == sorted(sources)
    for name, module in sources.items():
        defining = importlib.import_module(f"cipm_core.gait.{module}")
        assert getattr(gait, name) is getattr(defining, name), name
    assert set(gait.__all__) <= set(dir(gait))


def test_an_unknown_name_is_an_attribute_error() -> None:
    """A name the package does not export raises AttributeError (``hasattr`` is False)."""
    with pytest.raises(AttributeError, match="no attribute 'plan_walks'"):
        _ = gait.plan_walks  # type: ignore[attr-defined]
    assert not hasattr(gait, "plan_walks")
