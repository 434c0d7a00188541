#!/usr/bin/env python3
"""Check the Parquet tables of a collected sweep against what the Rust side says it wrote.

Usage: python scripts/check_tables.py RESULTS_DIR

Reads RESULTS_DIR/tables/check.json (written by `durian collect`) and, for every table it lists,
reads the Parquet file with pyarrow (an independent reader) and checks: the row count, the column
names, order and types, the `unit` field metadata of every column, the file's key-value metadata,
every value check.json quotes (first, middle and last rows), and that no float column holds NaN or
inf. Every Parquet file in tables/ must be listed. Exits 1 on any mismatch, printing them all.

Units from pandas and polars: both drop Arrow field metadata, so `units.parquet` lists
(table, column, unit, meaning) for every column of the other tables. With pandas and polars
installed (scripts/requirements.txt), each reads every table and `units.parquet` and must find
the columns check.json lists, integer columns as integers, and every column's unit in
units.parquet. Without them the check is skipped with a note, unless DURIAN_REQUIRE_READERS=1
(scripts/test.sh sets it), which makes a missing reader an error.

How a pandas user gets the unit of a column:

    units = pd.read_parquet("results/X/tables/units.parquet")
    unit = units.set_index(["table", "column"]).loc[("flow_curves.parquet", "sxy_e"), "unit"]
"""

import importlib
import json
import math
import os
import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

TYPES = {
    "double": (pa.float64(),),
    "double (null: undefined)": (pa.float64(),),
    "uint64": (pa.uint64(),),
    "bool": (pa.bool_(),),
    "string": (pa.string(), pa.large_string()),
}


def same(expected, got):
    """Floats compare to 1e-12 relative (JSON round-trips f64 exactly; this is slack)."""
    if isinstance(expected, float) or isinstance(got, float):
        if expected is None or got is None:
            return False
        return math.isclose(float(expected), float(got), rel_tol=1e-12, abs_tol=0.0)
    return expected == got


def check_table(path, spec):
    errors = []
    try:
        table = pq.read_table(path)
    except Exception as e:  # noqa: BLE001 - any read failure is a check failure
        return [f"{path.name}: pyarrow cannot read it: {e}"]
    if table.num_rows != spec["rows"]:
        errors.append(f"{path.name}: {table.num_rows} rows, check.json says {spec['rows']}")
    names = [c["name"] for c in spec["columns"]]
    if table.schema.names != names:
        errors.append(f"{path.name}: columns {table.schema.names} != {names}")
    for col in spec["columns"]:
        if col["name"] not in table.schema.names:
            continue
        field = table.schema.field(col["name"])
        if field.type not in TYPES[col["type"]]:
            errors.append(f"{path.name}:{col['name']}: type {field.type}, expected {col['type']}")
        unit = (field.metadata or {}).get(b"unit")
        if unit is None or unit.decode() != col["unit"]:
            errors.append(f"{path.name}:{col['name']}: unit {unit!r}, expected {col['unit']!r}")
        if pa.types.is_floating(field.type):
            column = table.column(col["name"])
            # Nulls are allowed (undefined values, "double (null: undefined)"); NaN/inf never.
            if len(column) - column.null_count and not pc.all(pc.is_finite(column)).as_py():
                errors.append(f"{path.name}:{col['name']}: holds NaN or inf")
    meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
    for key, value in spec["metadata"].items():
        if meta.get(key) != value:
            errors.append(f"{path.name}: metadata {key}={meta.get(key)!r}, expected {value!r}")
    for v in spec["values"]:
        name, row = v["column"], v["row"]
        if name not in table.schema.names or row >= table.num_rows:
            errors.append(f"{path.name}: no value at {name}[{row}]")
            continue
        got = table.column(name)[row].as_py()
        if not same(v["value"], got):
            errors.append(f"{path.name}: {name}[{row}] = {got!r}, expected {v['value']!r}")
    return errors


def read_with(reader, path):
    """(column names, {column: is integer dtype}, rows as list of dicts) via pandas or polars."""
    if reader == "pandas":
        import pandas as pd

        df = pd.read_parquet(path)
        ints = {c: df[c].dtype.kind in "iu" for c in df.columns}
        return list(df.columns), ints, df.to_dict("records")
    import polars as pl

    df = pl.read_parquet(path)
    ints = {c: df[c].dtype.is_integer() for c in df.columns}
    return list(df.columns), ints, df.to_dicts()


def check_readers(tables, check):
    """Every table through pandas and polars: columns, integer types, units from units.parquet."""
    errors = []
    if "units.parquet" not in check["tables"]:
        return ["units.parquet: not written (readers that drop field metadata see no units)"]
    for reader in ("pandas", "polars"):
        try:
            importlib.import_module(reader)
        except ImportError:
            if os.environ.get("DURIAN_REQUIRE_READERS") == "1":
                errors.append(f"{reader}: not installed (pip install -r scripts/requirements.txt)")
            else:
                print(f"{reader}: not installed; its check is skipped")
            continue
        _, _, rows = read_with(reader, tables / "units.parquet")
        units = {(r["table"], r["column"]): r["unit"] for r in rows}
        for name, spec in sorted(check["tables"].items()):
            cols, ints, _ = read_with(reader, tables / name)
            want = [c["name"] for c in spec["columns"]]
            if cols != want:
                errors.append(f"{reader} {name}: columns {cols} != {want}")
                continue
            for c in spec["columns"]:
                if c["type"] == "uint64" and not ints[c["name"]]:
                    errors.append(f"{reader} {name}:{c['name']}: integer column read as non-integer")
                if name == "units.parquet":
                    continue
                got = units.get((name, c["name"]))
                if got != c["unit"]:
                    errors.append(f"{reader} {name}:{c['name']}: units.parquet says {got!r}, "
                                  f"expected {c['unit']!r}")
        print(f"{reader}: read {len(check['tables'])} tables, units of every column found")
    return errors


def main(argv):
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    tables = Path(argv[1]) / "tables"
    check_path = tables / "check.json"
    if not check_path.is_file():
        print(f"{check_path}: missing; run `durian collect` first", file=sys.stderr)
        return 1
    check = json.loads(check_path.read_text())
    errors = []
    listed = set(check["tables"])
    on_disk = {p.name for p in tables.glob("*.parquet")}
    for extra in sorted(on_disk - listed):
        errors.append(f"{extra}: in tables/ but not in check.json (stale or foreign table)")
    for name, spec in sorted(check["tables"].items()):
        path = tables / name
        if not path.is_file():
            errors.append(f"{name}: listed in check.json but missing")
            continue
        errs = check_table(path, spec)
        errors.extend(errs)
        status = "ok" if not errs else f"{len(errs)} problem(s)"
        print(f"{name}: {spec['rows']} rows, {len(spec['columns'])} columns, "
              f"{len(spec['values'])} values checked: {status}")
    errors.extend(check_readers(tables, check))
    for e in errors:
        print(f"MISMATCH {e}", file=sys.stderr)
    if errors:
        return 1
    print(f"all {len(listed)} tables match check.json")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
