"""The MTL reader: materials as the statements they were written with.

Written here because neither candidate keeps what the conversion needs with
the place it was read: trimesh's ``parse_mtl`` keeps raw tokens without line
numbers (and reads comments as keys), and the tinyobjloader binding on PyPI
(2019) does not build without pybind11's headers. This reader keeps every
statement with its ``FILE:LINE``, so that materials.json can cite it and a
warning can name it.

A :class:`Material` holds the last statement of each keyword (a repeated
keyword is a warning); texture statements (``map_*``, ``bump``, ``disp``,
``decal``, ``refl``, ``norm``) are parsed into :class:`TextureRef` with their
options (``-s``, ``-o``, ``-clamp``, ``-bm`` ...), before or after the file name.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from mi_local.convert.text import Statement, Warn, numbers, statements

#: statements whose arguments are numbers (count: exact, or (min, max))
NUMERIC = {"Ka": (1, 3), "Kd": (1, 3), "Ks": (1, 3), "Ke": (1, 3), "Tf": (1, 3), "Kt": (1, 3),
           "Ns": 1, "Ni": 1, "d": 1, "Tr": 1, "illum": 1, "sharpness": 1,
           "Pr": 1, "Pm": 1, "Ps": 1, "Pc": 1, "Pcr": 1, "aniso": 1, "anisor": 1}
TEXTURES = {"map_Ka", "map_Kd", "map_Ks", "map_Ke", "map_Ns", "map_d", "map_Tr", "map_bump",
            "bump", "disp", "decal", "refl", "norm", "map_Pr", "map_Pm", "map_Ps",
            "map_Pc", "map_Pcr", "map_aniso", "map_anisor", "map_Ni", "map_Tf"}
#: texture options and how many arguments each takes ((lo, hi): as many numbers as there are)
OPTIONS = {"-blendu": 1, "-blendv": 1, "-boost": 1, "-cc": 1, "-clamp": 1, "-imfchan": 1,
           "-texres": 1, "-type": 1, "-bm": 1, "-mm": 2, "-o": (1, 3), "-s": (1, 3),
           "-t": (1, 3)}
_CANONICAL = {k.lower(): k for k in (*NUMERIC, *TEXTURES)}


@dataclass
class TextureRef:
    """A texture statement: its file (resolved beside the MTL; None if missing) and options."""

    stmt: Statement
    name: str
    path: Path | None
    options: dict[str, tuple[str, ...]] = field(default_factory=dict)


@dataclass
class Material:
    name: str
    stmt: Statement  # its newmtl
    values: dict[str, Statement] = field(default_factory=dict)
    numbers: dict[str, list[float]] = field(default_factory=dict)  # checked: finite, >= 0
    textures: dict[str, TextureRef] = field(default_factory=dict)
    unknown: list[Statement] = field(default_factory=list)
    ignored: list[tuple[Statement, str]] = field(default_factory=list)  # (statement, why)

    def read(self) -> list[Statement]:
        """Every statement read for this material, in file order."""
        found = [self.stmt, *self.values.values(), *(t.stmt for t in self.textures.values()),
                 *self.unknown, *(s for s, _ in self.ignored)]
        return sorted(found, key=lambda s: (s.file, s.line))


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def parse_texture(stmt: Statement, folder: Path, warn: Warn) -> TextureRef | None:
    """A texture statement's options and file; None (with a warning) when it names none."""
    args, options, words, i = stmt.args, {}, [], 0
    while i < len(args):
        token = args[i]
        if token in OPTIONS:
            n = OPTIONS[token]
            if isinstance(n, tuple):  # as many numbers as follow, up to n[1]
                j = i + 1
                while j < len(args) and j - i - 1 < n[1] and _is_number(args[j]):
                    j += 1
                count = j - i - 1
            else:
                count = n
            values = args[i + 1:i + 1 + count]
            if len(values) < (n[0] if isinstance(n, tuple) else n):
                warn(f"{stmt.at}: texture option {token} lacks its value; option ignored")
            else:
                options[token] = tuple(values)
            i += 1 + count
            continue
        if token.startswith("-") and not words and i + 1 < len(args):
            warn(f"{stmt.at}: unknown texture option {token!r}; ignored")
            i += 1
            continue
        words.append(token)
        i += 1
    if not words:
        warn(f"{stmt.at}: {stmt.keyword} names no file; statement ignored")
        return None
    name = " ".join(words)
    path = (folder / name.replace("\\", "/"))
    if not path.is_file():
        warn(f"{stmt.at}: texture {name!r} not found beside the MTL; {stmt.keyword} ignored "
             "(the constant value is used)")
        path = None
    return TextureRef(stmt, name, path, options)


def read_mtl(path: Path, warn: Warn, materials: dict[str, Material] | None = None
             ) -> dict[str, Material]:
    """Materials of ``path`` added to ``materials`` (several mtllib files share one dict).

    Raises OSError when the file cannot be read."""
    materials = {} if materials is None else materials
    current: Material | None = None
    for stmt in statements(path, warn):
        keyword = stmt.keyword
        if keyword.lower() == "newmtl":  # keywords in any case, as the others (KD, ILLUM)
            name = " ".join(stmt.args)
            if not name:
                warn(f"{stmt.at}: newmtl without a name; its statements go to 'unnamed'")
                name = "unnamed"
            if name in materials:
                warn(f"{stmt.at}: duplicate material {name!r} (first at "
                     f"{materials[name].stmt.at}); the later definition is used")
            current = materials[name] = Material(name, stmt)
            continue
        if current is None:
            warn(f"{stmt.at}: {keyword!r} before any newmtl; ignored")
            continue
        canonical = _CANONICAL.get(keyword.lower())
        if canonical is None:
            current.unknown.append(stmt)
            warn(f"{stmt.at}: unknown statement {keyword!r}; listed as unmapped")
            continue
        if canonical == "refl" and stmt.args and all(_is_number(a) for a in stmt.args):
            # "Refl 0.4 0.4 0.4" (some exporters): a reflection colour, not a file name
            current.ignored.append((stmt, "a reflection colour (not the spec's refl map): "
                                    "Mitsuba traces reflections, illum decides them"))
            continue
        if canonical in TEXTURES:
            ref = parse_texture(stmt, path.parent, warn)
            if ref is not None:
                current.textures[canonical] = ref
            else:
                current.ignored.append((stmt, "names no texture file"))
            continue
        count = NUMERIC[canonical]
        hi = count if isinstance(count, int) else count[1]
        parsed = stmt
        if len(stmt.args) > hi and all(_is_number(a) for a in stmt.args[:hi]):
            # "Kd 0.5 0.4 0.3 1": the first values, as tinyobjloader and Blender read them
            warn(f"{stmt.at}: {stmt.text}: more than {hi} value{'s' * (hi > 1)}; the rest "
                 "is ignored")
            parsed = replace(stmt, args=stmt.args[:hi])
        values = numbers(parsed, count, warn)
        if values is None:
            current.ignored.append((stmt, "malformed or not finite; ignored"))
            continue
        if len(values) == 2:  # r g without b: completed as tinyobjloader's parseReal3 does
            warn(f"{stmt.at}: {stmt.text}: two components; the third is taken as 0")
            values = [*values, 0.0]
        previous = current.values.get(canonical)
        if previous is not None:
            warn(f"{stmt.at}: {keyword} repeats {previous.at}; the later one is used")
        current.values[canonical] = stmt
        current.numbers[canonical] = values
    return materials
