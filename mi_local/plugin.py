"""Variant-free plugin classes and their registration with Mitsuba.

A Mitsuba base class such as ``mi.BSDF`` is a different (nanobind) type in each
variant, and nanobind allows a single base only. So a plugin in this package is
written once as a plain Python class that derives from :class:`BSDFPlugin`,
:class:`EmitterPlugin` or :class:`IntegratorPlugin`; :func:`build_class` turns it
into a subclass of the *active* variant's base at registration time. Inside the
methods, ``mi.Float``, ``mi.Vector3f``, ... resolve to the active variant, so the
code carries nothing variant-specific.

Rules for a plugin class:

* set ``NAME`` (the XML ``type``) and write ``__init__(self, props)`` without
  calling the base constructor: :func:`build_class` calls it first;
* do not use zero-argument ``super()``: the methods are re-bound into a new class.
"""

from __future__ import annotations

import mitsuba as mi


class Plugin:
    """Marker base of every mi_local plugin."""

    NAME: str = ""
    KIND: str = ""

    def to_string(self) -> str:
        return f"{type(self).__name__}[{self.NAME}]"


class BSDFPlugin(Plugin):
    KIND = "bsdf"

    def eval_pdf(self, ctx, si, wo, active=True):
        return self.eval(ctx, si, wo, active), self.pdf(ctx, si, wo, active)


class EmitterPlugin(Plugin):
    KIND = "emitter"


class IntegratorPlugin(Plugin):
    KIND = "integrator"


def _base(kind: str) -> type:
    return {
        "bsdf": mi.BSDF,
        "emitter": mi.Emitter,
        "integrator": mi.SamplingIntegrator,
    }[kind]


def _register_fn(kind: str):
    return {
        "bsdf": mi.register_bsdf,
        "emitter": mi.register_emitter,
        "integrator": mi.register_integrator,
    }[kind]


def build_class(cls: type[Plugin]) -> type:
    """A subclass of the active variant's Mitsuba base with the methods of ``cls``."""
    base = _base(cls.KIND)
    namespace: dict = {}
    for klass in reversed(cls.__mro__[:-1]):  # object excluded; subclasses win
        namespace.update(
            {k: v for k, v in vars(klass).items() if k not in ("__dict__", "__weakref__")}
        )
    user_init = namespace.pop("__init__", None)

    def __init__(self, props):
        base.__init__(self, props)
        if user_init is not None:
            user_init(self, props)

    namespace["__init__"] = __init__
    namespace["__qualname__"] = cls.__qualname__
    return type(cls.__name__, (base,), namespace)


def register_class(cls: type[Plugin]) -> str:
    """Register ``cls`` for the active variant under ``cls.NAME``."""
    built = build_class(cls)
    _register_fn(cls.KIND)(cls.NAME, lambda props: built(props))
    return cls.NAME
