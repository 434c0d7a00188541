"""Shared look of durian's figures: a colour-blind-safe palette, 10⁻⁴-style numbers, marker
codes for incomplete and unreliable points, and the annotation of size, strain and seeds.

Imported by figures.py, fig2_5.py, fig2_6.py and finite_size.py; not a program of its own.
"""

import numpy as np

# Okabe & Ito (2008), "Color Universal Design": distinguishable under the common colour-vision
# deficiencies. Yellow (#F0E442) is left out: it is not legible on white.
OKABE_ITO = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000"]

# Elastic, viscous, total: the thesis' blue, red, black, in their colour-blind-safe shades.
PART_COLOURS = {"elastic": "#0072B2", "viscous": "#D55E00", "total": "#000000"}

SUPERSCRIPT = str.maketrans("-0123456789.", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹·")


def sci(x, digits=2):
    """A number as a reader writes it: 10⁻⁴, 3.2×10⁻⁵, 0.87; never 0.0001 or 1e-05."""
    x = float(x)
    if x == 0 or not np.isfinite(x):
        return f"{x:g}"
    if 0.1 <= abs(x) < 1e4:
        return f"{x:.{digits + 2}g}"
    e = int(np.floor(np.log10(abs(x))))
    m = x / 10.0**e
    if abs(m - round(m)) < 10 ** (-digits):
        m = round(m)
    exp = str(e).translate(SUPERSCRIPT)
    return f"10{exp}" if m == 1 else f"{m:.{digits}g}×10{exp}"


def colours(n):
    """n distinguishable colours: Okabe–Ito up to 7, then viridis (colour-blind safe and
    monotone in lightness; its last 15 %, yellow, dropped as illegible on white)."""
    if n <= len(OKABE_ITO):
        return OKABE_ITO[:n]
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("viridis")
    return [cmap(0.85 * i / max(1, n - 1)) for i in range(n)]


def point_kinds(cols, mask=None, quantity=None):
    """Masks (good, incomplete, unreliable) of a flow table's rows. Unreliable by the plotted
    quantity's own flag `<quantity>_reliable` (its error bar failed the length checks or it
    drifts) when the table has one; otherwise, and for older tables, when any quantity's error
    bar failed (`reliable` false) or any drifts (`drifting`). An incomplete point is shown as
    incomplete whatever its reliability."""
    n = len(cols["phi"])
    mask = np.ones(n, bool) if mask is None else mask
    complete = np.asarray(cols.get("complete", np.ones(n, bool)), bool)[mask]
    own = f"{quantity}_reliable"
    if quantity is not None and own in cols:
        reliable = np.asarray(cols[own], bool)[mask]
    else:
        reliable = np.asarray(cols.get("reliable", np.ones(n, bool)), bool)[mask]
        reliable &= ~np.asarray(cols.get("drifting", np.zeros(n, bool)), bool)[mask]
    incomplete = ~complete
    unreliable = complete & ~reliable
    return ~(incomplete | unreliable), incomplete, unreliable


def marker_legend(ax, kinds_present, loc="lower right", **kw):
    """A second legend explaining the marker codes that appear in the axes (`kw` to ax.legend,
    e.g. bbox_to_anchor to put it outside)."""
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], ls="none", marker="o", color="0.3", ms=5, label="reliable")]
    if kinds_present.get("incomplete"):
        handles.append(Line2D([], [], ls="none", marker="o", mfc="none", color="0.3", ms=5,
                              label="job unfinished"))
    if kinds_present.get("unreliable"):
        handles.append(Line2D([], [], ls="none", marker="D", mfc="none", color="0.3", ms=5,
                              label="unreliable (short series or drifting)"))
    if kinds_present.get("negative"):
        handles.append(Line2D([], [], ls="none", marker="x", color="0.3", ms=5,
                              label="mean < 0 (|mean| shown)"))
    handles.append(Line2D([], [], ls="none", marker="", label="bars: 1 s.e. (hidden = < marker)"))
    first = ax.get_legend()
    leg = ax.legend(handles=handles, loc=loc, fontsize=6, frameon=True, **kw)
    if first is not None:
        ax.add_artist(first)
    return leg


def annotate(ax, text, loc="upper left"):
    """A small box with N, L, strain and seeds, so a figure carries its own provenance."""
    xy = {"upper left": (0.02, 0.98, "left", "top"), "lower left": (0.02, 0.02, "left", "bottom"),
          "upper right": (0.98, 0.98, "right", "top"),
          "lower right": (0.98, 0.02, "right", "bottom")}[loc]
    ax.text(xy[0], xy[1], text, transform=ax.transAxes, ha=xy[2], va=xy[3], fontsize=6.5,
            bbox=dict(boxstyle="round,pad=0.3", fc="white", ec="0.7", lw=0.5))


def run_label(n=None, box=None, strain=None, transient=None, seeds=None):
    """'N = 992–1046, L = 75, 20 strain (first 1.5 dropped), 2 seeds' from whatever is known;
    `box` is a number, an array of them, or the finished 'L = …' text."""
    parts = []
    if n is not None and len(np.atleast_1d(n)):
        n = np.atleast_1d(n)
        parts.append(f"N = {int(n.min())}" if n.min() == n.max()
                     else f"N = {int(n.min())}–{int(n.max())}")
    if isinstance(box, str):
        parts.append(box)  # written by the caller, e.g. 'L = 46.3–47.9 r_s'
    elif box is not None:
        b = np.unique(np.round(np.atleast_1d(box), 3))
        parts.append("L = " + ", ".join(f"{v:g}" for v in b) + " r_s")
    if strain is not None:
        s = f"{float(strain):g} strain"
        if transient is not None:
            s += f" (first {float(transient):g} dropped)"
        parts.append(s)
    if seeds is not None:
        s = np.unique(np.atleast_1d(seeds))
        parts.append(f"{int(s.max())} seed{'s' if s.max() > 1 else ''}" if len(s) == 1
                     else f"{int(s.min())}–{int(s.max())} seeds")
    return ", ".join(parts)


def base_scene(meta):
    """The sweep's base scene from a table's metadata (`sweep.base_scene`), or {}."""
    import json

    try:
        return json.loads(meta.get("sweep.base_scene", "{}"))
    except ValueError:
        return {}


def log_log(ax):
    """Both axes logarithmic, major ticks written as sci() writes them, minor ones unlabelled."""
    import matplotlib.pyplot as plt

    ax.set_xscale("log")
    ax.set_yscale("log")
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_formatter(plt.FuncFormatter(lambda x, _: sci(x)))
        axis.set_minor_formatter(plt.NullFormatter())


def save(fig, out, dpi=130):
    """Lays out, writes (making the folder) and names the figure on stdout."""
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    print(out)


def read_parquet(path):
    """(columns as numpy arrays, file metadata as str) of one Parquet table."""
    import pyarrow.parquet as pq

    t = pq.read_table(path)
    cols = {n: (np.asarray(t.column(n).to_pylist()) if t.schema.field(n).type == "string"
                else t.column(n).to_numpy()) for n in t.schema.names}
    meta = {k.decode(): v.decode() for k, v in (t.schema.metadata or {}).items()}
    return cols, meta
