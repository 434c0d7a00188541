"""The content hash of a Parquet file for scripts/golden.sh: every column's name, its unit and
doc, and its values as float64 bits (integer columns cast exactly: counts stay below 2**53), and
the file metadata except the writer's provenance (durian.version, durian.git_commit,
durian.numerics_version) and Arrow's own schema record. So a count stored as an integer instead
of a double, or a newer binary's commit, is not a change of result; a value that moves by one
bit is."""
import hashlib
import json
import sys

import pyarrow as pa
import pyarrow.parquet as pq

PROVENANCE = {"durian.version", "durian.git_commit", "durian.numerics_version", "ARROW:schema"}

t = pq.read_table(sys.argv[1])
h = hashlib.sha256()
for field, col in zip(t.schema, t.columns):
    meta = {k.decode(): v.decode() for k, v in (field.metadata or {}).items()}
    h.update(json.dumps([field.name, meta], sort_keys=True).encode())
    col = col.combine_chunks()
    if pa.types.is_integer(col.type) or pa.types.is_floating(col.type):
        h.update(col.cast(pa.float64()).to_numpy(zero_copy_only=False).tobytes())
    else:
        h.update(json.dumps(col.to_pylist()).encode())
meta = {k.decode(): v.decode() for k, v in (t.schema.metadata or {}).items()}
h.update(json.dumps({k: v for k, v in meta.items() if k not in PROVENANCE}, sort_keys=True).encode())
print(h.hexdigest()[:16])
