"""``mi-local stability [--quick] [--out DIR]``: print the table, write it, exit 1 if a row fails."""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING

from mi_local._cliutil import add_debug_flag

if TYPE_CHECKING:
    from mi_local.stability.cases import Case


def cmd_stability(args) -> int:
    from mi_local.stability.table import format_table, run, write

    def progress(case: Case, row: dict) -> None:
        if not row["passed"] and not args.quiet:
            print(f"FAIL {case.id}: {row['reason']}", file=sys.stderr)

    rows = run(quick=args.quick, progress=progress)
    print(format_table(rows))
    for path in write(rows, args.out):
        if not args.quiet:
            print(path)
    return 0 if all(r["passed"] for r in rows) else 1


def add_stability_command(subparsers) -> None:
    """Register ``mi-local stability [--quick] [--out DIR]``."""
    s = subparsers.add_parser("stability", help="run the numerical-stability table "
                              "(stiff and extreme cases); exit 1 if a row fails")
    s.add_argument("--quick", action="store_true", help="skip the slow rows (the renders)")
    s.add_argument("--out", default="out/stability", help="output folder (default "
                   "out/stability): stability.json, .csv, .md")
    s.add_argument("-q", "--quiet", action="store_true", help="print only the table")
    add_debug_flag(s)
    s.set_defaults(func=cmd_stability)
