"""Finding the embedded scenes and loading them with a material swapped in.

``scenes/`` is installed as the package ``mi_local.scenes`` (see
pyproject.toml), so :func:`find_scene` works from a checkout and from an
installed wheel alike. Experiments name a scene file and *override* elements of
it: the element with a given ``id`` (e.g. ``material``) or the top-level
``integrator`` is replaced by a plugin described as a small dict, so one
embedded scene serves every model without a copy per model.
"""

from __future__ import annotations

import hashlib
import importlib.resources
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path


def find_scene(name: str | Path) -> Path:
    """An existing path, else a file of the ``mi_local.scenes`` package."""
    path = Path(name)
    if path.is_file():
        return path
    resource = importlib.resources.files("mi_local.scenes").joinpath(str(name))
    if not resource.is_file():
        raise FileNotFoundError(f"scene {name!r}: not a file and not in mi_local.scenes")
    return Path(str(resource))


def _property(name: str, value) -> ET.Element:
    if isinstance(value, bool):
        return ET.Element("boolean", name=name, value=str(value).lower())
    if isinstance(value, int):
        return ET.Element("integer", name=name, value=str(value))
    if isinstance(value, float):
        return ET.Element("float", name=name, value=repr(value))
    if isinstance(value, (list, tuple)) and len(value) == 3:
        return ET.Element("rgb", name=name, value=", ".join(repr(float(v)) for v in value))
    if isinstance(value, Mapping):  # a nested plugin, e.g. a medium or a texture
        return plugin_element(value, name=name)
    return ET.Element("string", name=name, value=str(value))


def plugin_element(spec: Mapping, tag: str | None = None, name: str | None = None) -> ET.Element:
    """A Mitsuba XML element from ``{"type": ..., prop: value, ...}``.

    ``"_tag"`` sets the element tag (default: the tag of what it replaces).
    """
    spec = dict(spec)
    el = ET.Element(spec.pop("_tag", tag or "bsdf"), type=str(spec.pop("type")))
    if name:
        el.set("name", name)
    for key, value in spec.items():
        el.append(_property(key, value))
    return el


def scene_xml(name: str | Path, overrides: Mapping[str, Mapping] | None = None) -> str:
    """The scene's XML text with ``overrides`` applied.

    Keys are an element ``id`` anywhere in the scene, or a top-level tag
    (``integrator``, ``sensor``) for elements without an id.
    """
    root = ET.parse(find_scene(name)).getroot()
    for target, spec in (overrides or {}).items():
        parent, child = _locate(root, target)
        el = plugin_element(spec, tag=child.tag)
        if child.get("id"):
            el.set("id", child.get("id"))
        if child.get("name"):
            el.set("name", child.get("name"))
        parent[list(parent).index(child)] = el
    return ET.tostring(root, encoding="unicode")


def _locate(root: ET.Element, target: str) -> tuple[ET.Element, ET.Element]:
    for parent in root.iter():
        for child in parent:
            if child.get("id") == target:
                return parent, child
    for child in root:
        if child.tag == target:
            return root, child
    raise KeyError(f"scene has no element with id or top-level tag {target!r}")


def text_digest(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def load(name: str | Path, overrides: Mapping[str, Mapping] | None = None,
         defines: Mapping[str, object] | None = None):
    """``mi.load_string`` of :func:`scene_xml`, relative paths resolved from the scene's folder."""
    import mitsuba as mi

    folder = find_scene(name).parent
    resolver = mi.file_resolver()
    if str(folder) not in [str(p) for p in resolver]:
        resolver.prepend(str(folder))
    return mi.load_string(scene_xml(name, overrides), **{k: str(v) for k, v in
                                                          (defines or {}).items()})


def plugin_dict(spec: Mapping) -> dict:
    """The same plugin description for ``mi.load_dict`` (3-lists become ``rgb``)."""
    out = {}
    for key, value in spec.items():
        if isinstance(value, (list, tuple)) and len(value) == 3:
            value = {"type": "rgb", "value": [float(v) for v in value]}
        elif isinstance(value, Mapping):
            value = plugin_dict(value)
        out[key] = value
    return out
