"""``mi-local convert SCENE.obj --to physical|empirical [--mapping fit|walter|blender]
[--out DIR]``: see :mod:`mi_local.convert`."""

from __future__ import annotations

import sys
from pathlib import Path

from mi_local._cliutil import add_debug_flag


def cmd_convert(args) -> int:
    from mi_local._cliutil import UsageError
    from mi_local.convert import convert, summary_line

    obj_path = Path(args.scene)
    out = Path(args.out) if args.out else obj_path.with_name(f"{obj_path.stem}_{args.to}")
    if args.spp < 1 or args.res < 1:
        raise UsageError("--spp and --res must be >= 1")
    try:
        result = convert(obj_path, out, args.to, args.mapping, measure=not args.no_error,
                         spp=args.spp, res=args.res)
    except OSError as exc:  # a file the conversion could not read or write: the user's
        raise UsageError(f"{exc.filename or out}: {exc.strerror or exc}") from exc
    if not args.quiet:
        for name, record in result["materials"].items():
            print(summary_line(name, record))
        light = " (no emitter in the input: a point light and an environment added)" \
            if result["light_added"] else ""
        print(f"{result['scene']}{light}; {out / 'materials.json'}", file=sys.stdout)
    return 0


def add_convert_command(subparsers) -> None:
    from mi_local.convert.mapping import RULES

    p = subparsers.add_parser("convert", help="convert an OBJ/MTL scene into a Mitsuba scene "
                              "(faithful empirical or physical materials)")
    p.add_argument("scene", help="the .obj file (its mtllib files are read beside it)")
    p.add_argument("--to", choices=("physical", "empirical"), default="physical",
                   help="physical: Mitsuba built-ins only (default); empirical: the MTL "
                   "equations with mi_local's plugins")
    p.add_argument("--mapping", choices=RULES, default="fit", help="exponent-to-roughness "
                   "rule: the report's fit (default), Walter's, or Blender's importer curve")
    p.add_argument("--out", help="output folder (default: SCENE_<to> beside the .obj)")
    p.add_argument("--spp", type=int, default=64, help="the scene's default spp (64)")
    p.add_argument("--res", type=int, default=256, help="the scene's default resolution (256)")
    p.add_argument("--no-error", action="store_true", help="skip the preview renders that "
                   "measure each conversion's error")
    p.add_argument("-q", "--quiet", action="store_true", help="no per-material lines")
    add_debug_flag(p)
    p.set_defaults(func=cmd_convert)
