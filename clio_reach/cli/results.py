"""``clio-reach summary`` and ``clio-reach export``: a sweep's results as tables for people and
for other tools (the numbers of :mod:`clio_reach.sweeps.summary`, the rows of
:func:`clio_reach.sweeps.store.load_results`)."""

from __future__ import annotations

from pathlib import Path

import click

from ..errors import InputError

EXPORT_FORMATS = ("csv", "parquet")
#: what a flat export holds: the keys, the verdict, the plan and its replay, with units in the
#: names (list columns become ``;``-joined numbers in CSV)
EXPORT_COLUMNS = ("mu", "x_m", "y_m", "z_m", "status", "reason", "plan_source", "miss_distance_m",
                  "miss_source", "final_error_m", "land_x_m", "land_y_m", "land_z_m", "tf_s", "fun_N",
                  "fut_N", "fub_N", "push_frame", "t_controls_s", "fr_N", "fr_ropes_N", "kf_J",
                  "winch_energy_J", "winch_motor_J", "winch_brake_J", "winch_energy_ropes_J",
                  "min_clearance_m", "solve_time_s", "iterations", "attempts", "mirrored")
# the list columns, in a CSV cell: numbers joined by ";", and the ropes of fr_ropes_N by "|"
_CSV_LISTS = ("t_controls_s", "fr_N", "winch_energy_ropes_J")


def _csv_cell(values, sep: str = ";") -> str:
    return "" if values is None else sep.join(f"{v:.9g}" for v in values)


def provenance_lines(meta: dict) -> dict:
    """The provenance of a dataset, flat, for the summary's footer."""
    prov = meta.get("provenance") or {}
    out = {"dataset": meta.get("config_name"), "config_hash": meta.get("config_hash"),
           "created": meta.get("created"),
           "clio_reach_version": prov.get("clio_reach_version", meta.get("clio_reach_version"))}
    for key in ("git_commit", "solver_source_hash", "command"):
        if key in prov:
            out[key] = prov[key]
    if prov.get("libraries"):
        out["libraries"] = ", ".join(f"{k} {v}" for k, v in prov["libraries"].items() if v)
    if prov.get("machine"):
        m = prov["machine"]
        out["machine"] = f"{m.get('host')} ({m.get('platform')}, {m.get('cpus')} CPUs)"
    if meta.get("resumed_by"):
        out["resumed_by_other_solver_code"] = ", ".join(
            str(p.get("solver_source_hash")) for p in meta["resumed_by"] if isinstance(p, dict))
    return out


@click.command()
@click.argument("path", type=click.Path(path_type=Path))
@click.option("--format", "fmt", type=click.Choice(["table", "csv", "json", "markdown"]),
              default="table", show_default=True, help="Output format.")
@click.option("--no-provenance", is_flag=True, help="Leave out where the dataset comes from.")
def summary(path, fmt, no_provenance):
    """Per mu: targets, verdicts, reachable share, area [m²] and volume [m³], winch energy and
    solve-time statistics of a stored sweep (the numbers of plot friction and the nightly
    report), with the dataset's provenance."""
    from ..sweeps.store import dataset_metadata, load_results
    from ..sweeps.study import load_study, read_study_metadata, summarise_study
    from ..sweeps.summary import NEEDED_COLUMNS, format_summary, summarise

    study = read_study_metadata(path)
    if study is not None:  # a study folder: one row per (study value, mu)
        table = summarise_study(load_study(path, columns=NEEDED_COLUMNS), study["column"])
        click.echo(format_summary(table, fmt, None), nl=False)
        return
    df = load_results(path, columns=NEEDED_COLUMNS)
    prov = None if no_provenance else provenance_lines(dataset_metadata(path))
    click.echo(format_summary(summarise(df), fmt, prov), nl=False)


@click.command()
@click.argument("path", type=click.Path(path_type=Path))
@click.option("--format", "fmt", type=click.Choice(EXPORT_FORMATS), default=None,
              help="csv or parquet (default: from the extension of -o).")
@click.option("-o", "--output", type=click.Path(path_type=Path), required=True, help="The file to write.")
def export(path, fmt, output):
    """One flat file of a sweep's rows (keys, verdict, plan, replay; units in the column names)
    for tools outside Python."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    from ..sweeps.store import SCHEMA, load_results

    fmt = fmt or output.suffix.lstrip(".").lower()
    if fmt not in EXPORT_FORMATS:
        raise InputError("--format", fmt or str(output), "csv or parquet (or -o FILE.csv / FILE.parquet)")
    if output.is_dir():
        raise InputError("-o", str(output), "a file path", "it is a folder")
    df = load_results(path, columns=[c for c in EXPORT_COLUMNS if c not in ("mu", "x_m", "y_m", "z_m")])
    df = df[list(EXPORT_COLUMNS)]
    if fmt == "csv":
        for c in _CSV_LISTS:
            df[c] = [_csv_cell(a) for a in df[c]]
        df["fr_ropes_N"] = ["" if a is None else "|".join(_csv_cell(r) for r in a) for a in df["fr_ropes_N"]]
        table = pa.Table.from_pandas(df, preserve_index=False)
    else:
        table = pa.Table.from_pandas(df, schema=pa.schema([SCHEMA.field(c) for c in EXPORT_COLUMNS]),
                                     preserve_index=False)
    from ..sweeps.atomic import atomic_write

    def write(f):
        if fmt == "csv":
            pacsv.write_csv(table, f)
        else:
            pq.write_table(table, f, compression="zstd")

    try:  # complete or not at all, and on disk when the line below is printed (as the store's files)
        atomic_write(output, write)
    except OSError as exc:
        click.echo(f"clio-reach: error: writing {output} failed: {exc}", err=True)
        raise SystemExit(1) from None
    click.echo(f"wrote {output} ({len(df)} rows)")
