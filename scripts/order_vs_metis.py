#!/usr/bin/env python3
"""Fill and flops of durian's nested dissection against faer's AMD and METIS' (issue 31).

Usage: python3 scripts/order_vs_metis.py FINAL.json... [--skins 1e-9,0.6] [--reuse]

For each configuration and skin: the Verlet-pair graph from `examples/order_compare`
(GRAPH_OUT), METIS' nested dissection of it (pymetis, `pip install pymetis`; not in
requirements.txt, nothing else needs it), then the same example rates all three orders
(ORDER_FILE). Prints one line per order: nnz(L) and flops = sum of squared column counts of
the scalar Laplacian's simplicial factor. With --reuse the files are one run's successive
states (same bubbles): the first file's METIS order is also rated on each later file's graph,
which is what an order kept across re-analyses would cost. Build the example first:
    cargo build --release -p durian-core --example order_compare
"""

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pymetis

sys.path.insert(0, str(Path(__file__).parent))
from cargo_target import target_dir  # noqa: E402


def main(argv):
    skins = ["1e-9", "0.6"]
    files = []
    reuse = False
    it = iter(argv[1:])
    for a in it:
        if a == "--reuse":
            reuse = True
        elif a == "--skins":
            skins = next(it).split(",")
        else:
            files.append(a)
    if not files:
        print(__doc__, file=sys.stderr)
        return 2
    example = Path(target_dir()) / "release" / "examples" / "order_compare"
    if not example.is_file():
        sys.exit(f"{example}: not built; run cargo build --release -p durian-core --example order_compare")
    with tempfile.TemporaryDirectory() as tmp:
        graph, order = Path(tmp) / "graph.txt", Path(tmp) / "metis.txt"
        kept = {}
        for f in files:
            for skin in skins:
                env = dict(os.environ, GRAPH_OUT=str(graph))
                subprocess.run([example, f, skin], env=env, check=True, capture_output=True)
                adj = [[int(w) for w in line.split()] for line in graph.read_text().split("\n")[:-1]]
                t = time.perf_counter()
                perm, _ = pymetis.nested_dissection(adjacency=adj)
                secs = time.perf_counter() - t
                order.write_text("\n".join(map(str, perm)))
                env = dict(os.environ, ORDER_FILE=str(order))
                out = subprocess.run([example, f, skin], env=env, check=True, capture_output=True, text=True)
                text = out.stdout.replace(str(order), f"METIS (pymetis), ordered in {secs * 1e3:.1f} ms")
                print(text, end="")
                if reuse:
                    if skin not in kept:
                        kept[skin] = Path(tmp) / f"kept-{skin}.txt"
                        kept[skin].write_text(order.read_text())
                    else:
                        env = dict(os.environ, ORDER_FILE=str(kept[skin]))
                        out = subprocess.run([example, f, skin], env=env, check=True,
                                             capture_output=True, text=True)
                        print(out.stdout.splitlines()[-1].replace(str(kept[skin]), "METIS order of the first file"))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
