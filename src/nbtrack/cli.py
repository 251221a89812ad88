"""The ``nbtrack`` command.

Each sub-command lives in one ``_cmd_*`` function registered in :func:`build_parser`.
Input problems (:class:`nbtrack.errors.InputError`) print one clear line and exit with
status 2; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import NbtrackError


# --- nbtrack plume ---------------------------------------------------------------
def _add_plume(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plume", help="write the default (or a given) plume field and its picture")
    p.add_argument("field", nargs="?", help="a NetCDF/GeoTIFF field to show instead of the default")
    p.add_argument("--out", type=Path, help="NetCDF file to write (CF-style, kg m-3)")
    p.add_argument("--png", type=Path, help="PNG picture to write (log scale, level contours)")
    p.set_defaults(func=_cmd_plume)


def _cmd_plume(args: argparse.Namespace) -> int:
    raise NbtrackError("nbtrack plume is being written")


# --- parser ------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="nbtrack", description=__doc__.splitlines()[0])
    parser.add_argument("--debug", action="store_true", help="show tracebacks for errors")
    sub = parser.add_subparsers(dest="command", required=True)
    for add in (_add_plume,):
        add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except NbtrackError as exc:
        if args.debug:
            raise
        print(f"nbtrack {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
