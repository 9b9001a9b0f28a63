"""``register()``: make every plugin of the package loadable from Mitsuba scenes."""

from __future__ import annotations

import importlib
import pkgutil

import mitsuba as mi

from mi_local.plugin import Plugin, register_class

DEFAULT_VARIANT = "llvm_ad_rgb"
_SUBPACKAGES = ("mi_local.bsdfs", "mi_local.emitters", "mi_local.integrators")


def plugin_classes() -> list[type[Plugin]]:
    """Every plugin class of the package, found by scanning its plugin folders."""
    classes: list[type[Plugin]] = []
    for pkg_name in _SUBPACKAGES:
        pkg = importlib.import_module(pkg_name)
        for info in sorted(pkgutil.iter_modules(pkg.__path__), key=lambda i: i.name):
            if info.name.startswith("_"):
                continue
            module = importlib.import_module(f"{pkg_name}.{info.name}")
            for obj in vars(module).values():
                if (
                    isinstance(obj, type)
                    and issubclass(obj, Plugin)
                    and obj.NAME
                    and obj.__module__ == module.__name__
                ):
                    classes.append(obj)
    return classes


def register(variant: str | None = None) -> list[str]:
    """Set the variant (``llvm_ad_rgb`` if none is active) and register all plugins.

    Returns the registered plugin names. Calling it again, for the same or
    another variant, is harmless: the plugins are rebuilt for that variant.
    """
    if variant is not None:
        if variant not in mi.variants():
            raise ValueError(
                f"unknown Mitsuba variant {variant!r}; available: {', '.join(mi.variants())}"
            )
        mi.set_variant(variant)
    elif mi.variant() is None:
        mi.set_variant(DEFAULT_VARIANT)
    return [register_class(cls) for cls in plugin_classes()]


def plugin_class(name: str) -> type[Plugin]:
    """The plugin class registered under ``name`` (KeyError naming the known ones)."""
    for cls in plugin_classes():
        if cls.NAME == name:
            return cls
    known = ", ".join(c.NAME for c in plugin_classes())
    raise KeyError(f"no mi_local plugin {name!r} (known: {known})")


def plugins_of_kind(kind: str) -> list[type[Plugin]]:
    """The plugin classes of one family: "bsdf", "emitter" or "integrator"."""
    return [cls for cls in plugin_classes() if cls.KIND == kind]
