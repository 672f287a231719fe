"""Every public simulator function, class and method says what it does (units live there)."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import simulator


def _public_members():
    for info in pkgutil.iter_modules(simulator.__path__):
        mod = importlib.import_module(f"simulator.{info.name}")
        assert mod.__doc__, f"simulator.{info.name} has no module docstring"
        for name, obj in vars(mod).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != mod.__name__:
                continue
            if inspect.isclass(obj) or callable(obj):
                yield f"{mod.__name__}.{name}", obj
                if inspect.isclass(obj):
                    for mname, m in vars(obj).items():
                        if not mname.startswith("_") and callable(m):
                            yield f"{mod.__name__}.{name}.{mname}", m


def test_public_api_is_documented():
    missing = [name for name, obj in _public_members() if not (obj.__doc__ or "").strip()]
    assert missing == []
