#!/usr/bin/env python3
"""Merges the flow points of several collected sweeps of one system size into one table.

Usage: python scripts/merge_flow_points.py OUT_DIR TABLES_DIR...

For points run by a second, smaller sweep file whose scenes are a larger sweep's (same job
ids, e.g. sweeps/collapse_below_3e-6.toml for sweeps/collapse.toml) when the larger sweep's job
folders are gone and only its tables survive (docs/collapse/). With the job folders, copy them
into the larger sweep's jobs/ and run `durian collect` instead: that is the tool's own merge.

Rows are concatenated over the columns common to all inputs, in the first input's column
order; a (phi, shear_rate, n, dissipation) present in two inputs is refused, never averaged.
The first input's file metadata is kept (its base scene gives `durian finite-size` the box
size), with `merged_from` listing the inputs. flow_curves.parquet is merged the same way
(keyed by job) when every input has one.
"""

import sys
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq


def merge(paths, key):
    tables = [pq.read_table(p) for p in paths]
    common = [c for c in tables[0].column_names if all(c in t.column_names for t in tables)]
    seen = {}
    for p, t in zip(paths, tables):
        for row in zip(*(t.column(k).to_pylist() for k in key)):
            if row in seen:
                sys.exit(f"{p}: {dict(zip(key, row))} is also in {seen[row]}: refusing to merge")
            seen[row] = p
    parts = []
    for t in tables:
        cols = [t.column(c).cast(tables[0].schema.field(c).type) for c in common]
        parts.append(pa.table(cols, schema=pa.schema([tables[0].schema.field(c) for c in common])))
    out = pa.concat_tables(parts)
    meta = dict(tables[0].schema.metadata or {})
    meta[b"merged_from"] = ", ".join(str(p) for p in paths).encode()
    return out.replace_schema_metadata(meta)


def main(argv):
    if len(argv) < 4:
        print(__doc__, file=sys.stderr)
        return 2
    out = Path(argv[1])
    ins = [Path(a) for a in argv[2:]]
    out.mkdir(parents=True, exist_ok=True)
    fp = merge([d / "flow_points.parquet" for d in ins], ["phi", "shear_rate", "n", "dissipation"])
    pq.write_table(fp, out / "flow_points.parquet")
    print(f"{out / 'flow_points.parquet'}: {fp.num_rows} points")
    if all((d / "flow_curves.parquet").is_file() for d in ins):
        fc = merge([d / "flow_curves.parquet" for d in ins], ["job"])
        pq.write_table(fc, out / "flow_curves.parquet")
        print(f"{out / 'flow_curves.parquet'}: {fc.num_rows} jobs")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
