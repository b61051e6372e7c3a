"""`station history`: the calibration history of the station (station.registry).

    station history [--registry URL] [--robot SERIAL]     list certificates and checks
    station history --show ID                              one entry, its files and hashes
    station history --export CSV                           the list as CSV
    station history --make-current ID                      choose a robot's calibration

The registry: --registry (a path means SQLite), else STATION_REGISTRY, else the cell
config's [registry] url (--config), else an SQLite file in the user's data folder.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path
from typing import TYPE_CHECKING

from station import config, registry
from station.errors import StationError
from station.inputs.files import check_output_file
from station.inputs.outputs import add_force_option, refuse_existing

if TYPE_CHECKING:
    from station.model.calibration_report import JsonDoc
    from station.registry import Registry, RegistryLocation

CSV_COLUMNS = ("id", "kind", "recorded_utc", "measured_utc", "robot_serial", "controller",
               "method", "model", "verdict", "rmse_mm", "max_mm", "threshold_mm",
               "certificate_id", "calibration_digest", "current", "files")


def add_registry_option(parser: argparse.ArgumentParser) -> None:
    """--registry, worded the same in every command that reads or writes the history."""
    parser.add_argument(
        "--registry", metavar="PATH|URL", default=None,
        help="calibration history: an SQLite file or postgresql://user@host/db (password "
        "from STATION_REGISTRY_PASSWORD); default: $STATION_REGISTRY, the cell config's "
        "[registry] url, or the user's data folder")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "history",
        help="list the calibration history (certificates and drift checks)",
        description="List every certificate and drift check the station recorded; show one, "
        "export the list as CSV, or choose a robot's current calibration (rollback).",
    )
    add_registry_option(parser)
    parser.add_argument("--config", type=Path, metavar="CELL.toml",
                        help="cell configuration (for its [registry] url)")
    parser.add_argument("--robot", metavar="SERIAL", help="only this robot serial")
    action = parser.add_mutually_exclusive_group()
    action.add_argument("--show", type=int, metavar="ID", help="show one entry in full")
    action.add_argument("--export", type=Path, metavar="CSV", help="write the list as CSV")
    action.add_argument("--make-current", type=int, metavar="ID",
                        help="make certificate ID the current calibration of its robot")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    add_force_option(parser, "--export CSV")
    parser.set_defaults(run=run)


def open_registry(given: str | RegistryLocation | None,
                  config_path: Path | None = None) -> Registry:
    """The Registry the options name (see the module docstring), or the location given
    (`station run --force` records where it archived to the registry it checked)."""
    if isinstance(given, registry.RegistryLocation):
        return registry.Registry.open(given)
    url, password_env = "", "STATION_REGISTRY_PASSWORD"
    if config_path is not None:
        cell = config.cell.load_config(config_path)
        url, password_env = cell.registry.url, cell.registry.password_env
    return registry.Registry.open(registry.resolve(given, config_url=url,
                                                  password_env=password_env))


def _figure(value: float | None) -> str:
    return "-" if value is None else f"{value:.4f}"


def table(rows: list[JsonDoc]) -> str:
    """The entries as aligned text lines, oldest first."""
    header = (f"{'id':>4}  {'recorded (UTC)':<20}  {'kind':<11}  {'robot':<14}  "
              f"{'method/model':<18}  {'rmse mm':>8}  {'max mm':>8}  {'verdict':<11}  files")
    lines = [header]
    for r in rows:
        mark = " *" if r["current"] else ""
        lines.append(
            f"{r['id']:>4}  {r['recorded_utc']:<20}  {r['kind']:<11}  "
            f"{(r['robot_serial'] or '-'):<14}  {r['method'] + '/' + r['model']:<18}  "
            f"{_figure(r['rmse_mm']):>8}  {_figure(r['max_mm']):>8}  "
            f"{r['verdict'] + mark:<11}  {r['n_files']}")
    if len(lines) == 1:
        lines.append("(no entries)")
    lines.append("* = current calibration of the robot; station history --show ID for files "
                 "and hashes")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    if args.export is not None:
        check_output_file(args.export, "history CSV")
        refuse_existing([args.export], "history CSV", force=args.force, record=False)
    with open_registry(args.registry, args.config) as registry:
        if args.show is not None:
            entry = registry.entry(args.show)
            print(json.dumps(entry, indent=2))
            return 0
        if args.make_current is not None:
            entry = registry.make_current(args.make_current)
            print(f"entry {entry['id']} ({entry['certificate_id']}, recorded "
                  f"{entry['recorded_utc']}) is now the current calibration of robot "
                  f"{entry['robot_serial'] or '(no serial)'}")
            return 0
        rows = registry.entries(args.robot)
        if args.export is not None:
            _export([registry.entry(r["id"]) for r in rows], args.export)
            print(f"wrote {len(rows)} entries to {args.export}")
            return 0
        if args.json:
            print(json.dumps(rows, indent=2))
        else:
            print(f"registry {registry.location.shown}")
            print(table(rows))
    return 0


def _export(rows: list[JsonDoc], path: Path) -> None:
    try:
        with path.open("w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle)
            writer.writerow(CSV_COLUMNS)
            for r in rows:
                files = "; ".join(f"{f['name']}={f['path']} sha256:{f['sha256']}"
                                  for f in r["files"])
                writer.writerow(["" if r.get(c) is None else r[c] for c in CSV_COLUMNS[:-1]]
                                + [files])
    except OSError as exc:
        raise StationError(f"{path}: cannot write ({exc.strerror or exc})") from None
