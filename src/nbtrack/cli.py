"""The ``nbtrack`` command.

Each sub-command lives in one ``_cmd_*`` function registered in :func:`build_parser`.
Input problems (:class:`nbtrack.errors.InputError`) print one clear line and exit with
status 2; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import InputError, NbtrackError, shorten


# --- nbtrack plume ---------------------------------------------------------------
def _add_plume(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plume", help="write the default (or a given) plume field and its picture")
    p.add_argument("field", nargs="?", help="a NetCDF/GeoTIFF field or a receptor table (CSV, AERMOD "
                   "PLOTFILE) to show instead of the default; \"puff\": the default puff model")
    p.add_argument("--scenario", type=Path, help="show the plume of this scenario TOML (its plume, [puff] "
                   "section and plume_options)")
    p.add_argument("--family", type=int, metavar="SEED", help="show the plume family's member SEED "
                   "(nbtrack.plume.family; a scenario names it as plume = \"family:SEED\")")
    p.add_argument("--out", type=Path, help="NetCDF file to write (CF-style, kg m-3); a field in time "
                   "writes its frames along a CF time dimension (--hours, --every, --window)")
    g = p.add_argument_group("a field in time (the puff model, a NetCDF series)")
    g.add_argument("--at", type=float, help="field time, s, of the frame shown and drawn (default: the "
                   "scenario's plume_options.start_time, or 0)")
    g.add_argument("--hours", type=float, default=6.5, help="length of the series --out writes, h (default 6.5)")
    g.add_argument("--every", type=float, default=600.0, help="time between frames of --out, s (default 600)")
    g.add_argument("--window", action="store_true", help="write each frame as the mean over the --every s "
                   "before its time, with CF time_bnds (default: instantaneous frames)")
    p.add_argument("--png", type=Path, help="PNG picture to write (log scale, level contours)")
    p.add_argument("--geojson", type=Path, help="GeoJSON file of the true contours of the paper's levels "
                   "(lon/lat where the field is georeferenced, else metres)")
    _add_read_options(p)
    p.set_defaults(func=_cmd_plume)


def _add_read_options(p: argparse.ArgumentParser) -> None:
    """The options of :func:`nbtrack.plume.read_field` (docs/plume.md), shared by plume, run and ablate."""
    g = p.add_argument_group("reading a plume file")
    g.add_argument("--variable", help="data variable (NetCDF) or concentration column (table) to read")
    g.add_argument("--height", type=float, help="flight level, m, for a file with several heights "
                   "(picked or interpolated log-linearly)")
    g.add_argument("--cell", type=float, help="cell size, m, of the grid made from lat/lon data or "
                   "receptor points (default: the native size / the receptors' spacing)")
    g.add_argument("--crs", help="CRS of the file's coordinates where it does not say, e.g. EPSG:32632")
    g.add_argument("--units", help="concentration units where the file does not say, e.g. 'ug/m3'")
    g.add_argument("--molar-mass", type=float, help="molar mass, g/mol, to convert ppm/ppb/ppt by volume")
    g.add_argument("--temperature", type=float, help="air temperature, K, for ppm conversion (default 298.15)")
    g.add_argument("--pressure", type=float, help="air pressure, Pa, for ppm conversion (default 101325)")


def _read_options(args: argparse.Namespace) -> dict:
    """The read options given on the command line (the scenario's ``plume_options`` names)."""
    names = ("variable", "height", "cell", "crs", "units", "molar_mass", "temperature", "pressure")
    return {n: getattr(args, n) for n in names if getattr(args, n, None) is not None}


def _cmd_plume(args: argparse.Namespace) -> int:
    """Load (or generate) the field, print what the reader did and its level geometry, write outputs."""
    import numpy as np

    from . import plume
    from .errors import InputError

    for path, option, suffixes in ((args.out, "--out", (".nc", ".nc4", ".tif", ".tiff")),
                                   (args.png, "--png", (".png", ".pdf", ".svg")),
                                   (args.geojson, "--geojson", (".geojson", ".json"))):
        if path is not None:
            _output_file(path, option, suffixes)  # before any work: a bad name is one line, nothing written
    if (args.field or args.scenario is not None) and args.family is not None:
        raise InputError("--family", args.family, "only one of a field file, --scenario and --family SEED")
    series, start = _plume_in_time(args)
    if series is not None and series.is_dynamic:
        fld, starts, source = series.frame(start if args.at is None else args.at), None, None
    elif series is not None:
        fld, series, starts, source = series, None, None, None
    elif args.family is not None:
        member = plume.family(args.family)
        fld, starts, source = member.field, plume.DEFAULT_START, (member.plume.source_x, member.plume.source_y)
        r = member.record
        print(f"family seed {member.seed}: class {member.klass}, {r['rejections']} draws rejected; single-vehicle "
              f"start ({r['start'][0]:g}, {r['start'][1]:g}) m, "
              + " / ".join(f"{lv['start_distance_m']:.0f}" for lv in r["levels"]) + " m from the levels' regions")
    else:
        p = plume.DEFAULT_PLUME
        fld, starts, source = plume.default_plume(), plume.DEFAULT_START, (p.source_x, p.source_y)
    g = fld.grid
    if series is not None:
        span = series.span
        print(f"{series.description}\n  in time: {'unbounded' if span is None else f'{span[0]:g}..{span[1]:g} s'}"
              f"; shown at field time {start if args.at is None else args.at:g} s")
        for note in series.notes:
            print(f"  - {note}")
    elif args.field:
        print(f"{args.field}: {g.nx} x {g.ny} cells of {g.dx:g} m over x {g.xmin:g}..{g.xmax:g} m, "
              f"y {g.ymin:g}..{g.ymax:g} m; max {fld.max:.3g} {fld.units}")
        for note in fld.notes:
            print(f"  - {note}")
        if fld.georef is not None:
            print(f"  - georeferenced: {fld.georef.name} (origin at {fld.georef.x_origin:.3f}, "
                  f"{fld.georef.y_origin:.3f} m of it)")
    else:
        print(fld)
    for level in plume.PAPER_LEVELS:
        r = fld.level_region(level)
        state = "closed" if r.closed else "NOT closed"
        print(f"  {level:.0e} kg m-3: {state}, {r.cells * fld.grid.dx ** 2 / 1e6:.3g} km2, "
              f"{r.margin:.0f} m from the border, {r.width:.0f} m wide")
    if starts is not None:
        print("  start positions (m): " + ", ".join(f"({x:g}, {y:g})" for x, y in starts))
    if args.out and series is not None:
        from .plume import write_series

        if not (args.hours > 0 and args.every > 0):
            raise InputError("--hours/--every", (args.hours, args.every), "durations > 0")
        times = start + np.arange(0.0, args.hours * 3600.0 + 1e-9, args.every)
        if args.window:
            times = times + args.every  # each mean covers the --every s before its time stamp
        print(f"wrote {write_series(series, times, args.out, window=args.every if args.window else None)} "
              f"({times.size} frames every {args.every:g} s)")
    elif args.out:
        print(f"wrote {plume.write_field(fld, args.out)}")
    if args.png:
        from .plots import plot_field

        print(f"wrote {plot_field(fld, args.png, plume.PAPER_LEVELS, starts=starts, source=source)}")
    if args.geojson:
        from .plume.contours import write_field_contours

        print(f"wrote {write_field_contours(fld, args.geojson, plume.PAPER_LEVELS)}")
    return 0


def _plume_in_time(args: argparse.Namespace):
    """The field ``nbtrack plume`` is asked about (the scenario's, ``puff``, or a file; static or in
    time) and the field time it starts at; ``(None, 0)`` for the default plume."""
    from . import scenario as sc
    from .sim import load_field

    if args.scenario is not None:
        scn = sc.load(args.scenario)
    elif args.field == "puff":
        scn = sc.paper_scenario().replace(plume="puff")
    else:
        scn = None
    if scn is not None:
        return load_field(scn), scn.plume_options.field_start
    if args.field:
        from .plume import read_field

        return read_field(args.field, **_read_options(args)), 0.0
    return None, 0.0


# --- nbtrack run / scenario / animate -------------------------------------------------
def _add_run(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="fly a mission (default: the paper's scenario on the embedded plume)")
    p.add_argument("scenario", nargs="?", type=Path, help="scenario TOML (default: the paper's)")
    p.add_argument("--plume", help="NetCDF/GeoTIFF field (or \"puff\", \"default\") to fly in instead of the "
                   "scenario's")
    p.add_argument("--hours", type=float, help="simulated duration, h (default: the scenario's)")
    p.add_argument("--seed", type=int, help="seed (default: the scenario's)")
    p.add_argument("--formulation", choices=("paper", "fast"), help="MILP formulation")
    p.add_argument("--out", type=Path, help="results folder (default: a new folder under runs/)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--force", action="store_true", help="replace an existing --out folder whole")
    _add_read_options(p)
    p.add_argument("--resume", type=Path, metavar="DIR",
                   help="continue the run whose checkpoint is in results folder DIR (its scenario is used)")
    p.set_defaults(func=_cmd_run)


def _resolved_scenario(args: argparse.Namespace):
    from . import scenario as sc

    scn = sc.load(args.scenario) if args.scenario else sc.paper_scenario()
    changes = {}
    if args.hours is not None:
        changes["duration"] = args.hours * 3600.0
    if args.seed is not None:
        changes["seed"] = args.seed
    if args.plume is not None:
        changes["plume"] = str(args.plume)
        if changes["plume"] != "puff":
            changes["puff"] = None  # the scenario's puff model gives way to the file
    if _read_options(args):
        changes["plume_options"] = {**scn.plume_options.model_dump(), **_read_options(args)}
    if getattr(args, "formulation", None):
        changes["control"] = {**scn.control.model_dump(), "formulation": args.formulation}
    return scn.replace(**changes) if changes else scn


def _new_run_folder(name: str) -> Path:
    import datetime

    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{name}-{stamp}"
    out, i = base, 1
    while out.exists():
        out, i = Path(f"{base}-{i}"), i + 1
    return out


def _cmd_run(args: argparse.Namespace) -> int:
    from .sim import RunInterrupted

    try:
        result = _resumed(args) if args.resume else _started(args)
    except RunInterrupted as stop:
        where, again = stop.result.out, stop.resume_as
        print(f"interrupted at t = {stop.result.metrics['sim_s']:g} s"
              + (f"; partial results and checkpoint in {where}; continue with: nbtrack run --resume {again}"
                 if where else ""), file=sys.stderr)
        return 130
    for w in result.metrics.get("warnings", []):
        print(f"warning: {w}", file=sys.stderr)
    print(_summary_table(result.metrics))
    print(f"results: {result.out}")
    return 0


def _started(args: argparse.Namespace):
    """A new run of the resolved scenario."""
    from .sim import run

    scn = _resolved_scenario(args)
    out = args.out or _new_run_folder(scn.name)
    return run(scn, out=out, progress=not args.quiet, force=args.force)


def _resumed(args: argparse.Namespace):
    """Continue the checkpoint in ``--resume DIR``; the scenario is the checkpoint's."""
    from .errors import InputError
    from .sim.loop import resume

    given = [name for name, v in (("scenario", args.scenario), ("--hours", args.hours), ("--seed", args.seed),
                                  ("--formulation", args.formulation), ("--out", args.out),
                                  ("--force", args.force or None)) if v is not None]
    given += [f"--{k.replace('_', '-')}" for k in _read_options(args)]
    if given:
        raise InputError("--resume", str(args.resume),
                         f"no {', '.join(given)} with it (the checkpoint holds the scenario; results go to DIR)")
    return resume(args.resume, plume=args.plume, progress=not args.quiet)


def _summary_table(m: dict) -> str:
    rows = [f"{'level kg/m3':>12} {'F1':>6} {'IoU':>6} {'mean m':>8} {'p95 m':>8} {'max m':>8} {'cover':>6} {'on-lvl':>6}"]
    for lv in m["levels"]:
        rows.append(f"{lv['level']:>12.0e} {lv['f1']:>6.3f} {lv['iou']:>6.3f} {lv['contour_mean_m']:>8.1f} "
                    f"{lv['contour_p95_m']:>8.1f} {lv['hausdorff_m']:>8.1f} {lv['coverage']:>6.3f} "
                    f"{lv['on_level_share']:>6.3f}")
    mpc = m["mpc"]
    rows.append(f"connected {m['connectivity_share']:.3f}  within d_com {m['within_dcom_share']:.3f}  "
                f"min pair {m['min_pair_distance_m']:.1f} m  samples {m['samples']}")
    rows.append(f"MPC median {mpc['median_ms']:.2f} ms  p95 {mpc['p95_ms']:.2f} ms  max {mpc['max_ms']:.1f} ms  "
                f"fallbacks {mpc['fallbacks']}/{mpc['solves']}")
    rows.append(f"{m['sim_s'] / 3600:.2f} h simulated in {m['wall_s']:.1f} s wall "
                f"(real-time factor {m['realtime_factor']:.0f})")
    return "\n".join(rows)


def _add_scenario(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("scenario", help="print or check a scenario")
    p.add_argument("scenario", nargs="?", type=Path, help="scenario TOML to check (default: the paper's)")
    p.add_argument("--dump", action="store_true", help="print the fully resolved scenario as TOML")
    p.set_defaults(func=_cmd_scenario)


def _cmd_scenario(args: argparse.Namespace) -> int:
    from . import scenario as sc

    scn = sc.load(args.scenario) if args.scenario else sc.paper_scenario()
    if args.dump:
        print(sc.dumps(scn), end="")
    else:
        print(f"{args.scenario or 'paper scenario'}: valid ({len(scn.vehicles)} vehicles, "
              f"{scn.duration / 3600:g} h)")
    return 0


# --- nbtrack milp-export --------------------------------------------------------------
def _add_milp_export(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("milp-export", help="write one controller step's MILP to MPS and print its solve")
    p.add_argument("state", type=Path, help="STATE.json: the subsystem's vehicles, controlled one first")
    p.add_argument("--out", type=Path, required=True, help="MPS (or .lp) file to write")
    p.add_argument("--formulation", choices=("paper", "fast"), help="MILP formulation (default: paper)")
    p.set_defaults(func=_cmd_milp_export)


def _cmd_milp_export(args: argparse.Namespace) -> int:
    import json

    from .control.export import export_step, load_state
    from .errors import OutputError

    out = _output_file(args.out, "--out", (".mps", ".lp"))
    summary = export_step(load_state(args.state), out, args.formulation, str(args.state))
    if not out.is_file() or out.stat().st_size == 0:
        raise OutputError(str(out), "the solver wrote no model there")
    print(json.dumps(summary))
    return 0 if summary["objective"] is not None else 1


def _output_file(path: Path, option: str, suffixes: tuple[str, ...]) -> Path:
    """``path`` if it names a file with one of ``suffixes`` in an existing folder (checked before any work)."""
    from .errors import InputError

    if path.suffix.lower() not in suffixes:
        raise InputError(option, str(path), f"a file name ending in {' or '.join(suffixes)}")
    if path.is_dir():
        raise InputError(option, str(path), "a file name (this is a folder)")
    if not path.parent.is_dir():
        raise InputError(option, str(path), f"a file in an existing folder ({path.parent} does not exist)")
    return path


# --- nbtrack ablate --------------------------------------------------------------
def _add_ablate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("ablate", help="sampler harness: one vehicle, no controller, each sampler and level")
    p.add_argument("--hours", type=float, default=2.0, help="flight time per run, h (default 2)")
    p.add_argument("--seeds", type=int, default=5, help="runs per start, level and sampler (default 5)")
    p.add_argument("--samplers", default="paper,random", help="comma-separated sampler names (default paper,random)")
    p.add_argument("--levels", default="1e-7,1e-6,1e-5", help="comma-separated levels, kg m-3 (default the paper's)")
    p.add_argument("--field", type=Path, help="a NetCDF/GeoTIFF field or receptor table to fly in instead of "
                   "the default plume")
    _add_read_options(p)
    p.add_argument("--outside", type=float, nargs=2, metavar=("X", "Y"),
                   help="the start outside the plume, m (default: the default plume's first start)")
    p.add_argument("--out", type=Path, default=Path("ablate"), help="folder for CSV, markdown and track pictures")
    p.set_defaults(func=_cmd_ablate)


def _cmd_ablate(args: argparse.Namespace) -> int:
    from .sim.harness import HarnessConfig, ablate, markdown_table

    from .errors import InputError

    names = tuple(n.strip() for n in args.samplers.split(",") if n.strip())
    try:
        levels = tuple(float(v) for v in args.levels.split(",") if v.strip())
    except ValueError:
        raise InputError("--levels", args.levels, "comma-separated concentrations in kg m-3") from None
    config = HarnessConfig(hours=args.hours, seeds=args.seeds, samplers=names, levels=levels)
    field = None
    if args.field is not None:
        from .plume import read_field

        field = read_field(args.field, **_read_options(args))
    _, rows, wall = ablate(field, config, args.out, outside=args.outside)
    print(markdown_table(rows), end="")
    print(f"{len(rows) * config.seeds} flights in {wall:.1f} s; report in {args.out}/")
    return 0


def _add_animate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("animate", help="animate a finished run's results folder: the truth at t beside the "
                       "map at t (mp4 with ffmpeg, else GIF)")
    p.add_argument("folder", type=Path, help="results folder written by nbtrack run")
    p.add_argument("--out", type=Path, help="file to write (default: FOLDER/animation.mp4, or .gif without ffmpeg)")
    p.add_argument("--frames", type=int, default=60, help="number of frames (default 60)")
    p.set_defaults(func=_cmd_animate)


def _cmd_animate(args: argparse.Namespace) -> int:
    from .errors import InputError
    from .scenario import load
    from .sim.loop import blas_limited, load_field
    from .sim.results import animate_folder

    if args.frames < 2:
        raise InputError("--frames", args.frames, "an integer >= 2")
    field = None
    config = args.folder / "config.toml"
    if config.is_file():  # a dynamic field is drawn as it moves (the puff model, or its file if still there)
        scn = load(config)
        if scn.plume == "puff" or (scn.plume != "default" and Path(scn.plume).is_file()):
            field = load_field(scn)
    with blas_limited():  # a reconstruction per frame (as in a run)
        print(f"animation: {animate_folder(args.folder, args.out, args.frames, field)}")
    return 0


# --- nbtrack sweep / report ----------------------------------------------------------
def _add_sweep(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="run a campaign (scenarios x strategies x seeds x values) on Dask")
    p.add_argument("sweep", type=Path, help="SWEEP.toml (see examples/sweep_small.toml)")
    p.add_argument("--out", type=Path, help="campaign folder (default: campaigns/NAME)")
    p.add_argument("--workers", type=int, default=2, help="local Dask worker processes (default 2)")
    p.add_argument("--scheduler", help="address of an existing Dask scheduler, e.g. tcp://HOST:8786")
    p.add_argument("--dry-run", action="store_true", help="validate and list the runs, run nothing")
    p.set_defaults(func=_cmd_sweep)


def _cmd_sweep(args: argparse.Namespace) -> int:
    from . import campaign

    spec = campaign.load_sweep(args.sweep)
    out = args.out or Path("campaigns") / spec.name
    runs = campaign.plan(spec, out, args.sweep.parent, str(args.sweep))
    if args.dry_run:
        print("\n".join(r.run_id for r in runs))
        print(f"{len(runs)} runs into {out}/runs/")
        return 0
    table = campaign.sweep(runs, out, workers=args.workers, scheduler=args.scheduler)
    print(f"table: {table}")
    return 0


def _add_report(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="summarise a campaign table: mean ± 95 %% CI, box plots, F1 over time")
    p.add_argument("table", type=Path, help="results.csv written by nbtrack sweep")
    p.add_argument("--out", type=Path, help="folder for summary.md and plots (default: the table's)")
    p.add_argument("--no-plots", action="store_true", help="print the summary only")
    p.set_defaults(func=_cmd_report)


def _cmd_report(args: argparse.Namespace) -> int:
    from .report import report

    text, written = report(args.table, args.out, plots=not args.no_plots)
    print(text, end="")
    for path in written:
        print(f"wrote {path}")
    return 0


# --- parser ------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="nbtrack", description=(
        "Cooperative N-boundary tracking of airborne plumes by a UAV team (Euler et al.): "
        "run the paper's mission, compare strategies, bring your own plume."))
    parser.add_argument("--debug", action="store_true", help="show tracebacks for errors")
    sub = parser.add_subparsers(dest="command", required=True)
    for add in (_add_plume, _add_run, _add_scenario, _add_animate, _add_milp_export, _add_ablate, _add_sweep,
                _add_report):
        add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run one command. Every failure is one line on stderr: bad input (:class:`InputError`) and
    unwritable output exit with status 2, Ctrl-C with 130, a closed pipe quietly with 141, anything
    unexpected with 1; ``--debug`` shows the traceback instead."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:  # nbtrack plume ... | head
        _silence_stdout()
        return 141
    except KeyboardInterrupt:
        if args.debug:
            raise
        print(f"nbtrack {args.command}: interrupted", file=sys.stderr)
        return 130
    except NbtrackError as exc:
        if args.debug:
            raise
        print(f"nbtrack {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        if args.debug:
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"nbtrack {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 -- a bug: one line, the traceback with --debug
        if args.debug:
            raise
        print(f"nbtrack {args.command}: internal error: {type(exc).__name__}: {shorten(str(exc), 300)} "
              "(run with --debug for the traceback, and please report it)", file=sys.stderr)
        return 1


def _silence_stdout() -> None:
    """After a closed pipe, point stdout at /dev/null so the interpreter's exit flush stays quiet."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
