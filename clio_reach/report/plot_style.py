"""The house style of every figure: column widths, rcParams, an Agg figure without pyplot, and
:func:`save_figure` (PNG, PDF or SVG by the extension, with fixed metadata: the same data gives
the same bytes).  Widths: :data:`COLUMN_WIDTH_IN` (3.5 in, one column of a two-column paper) or
:data:`PAGE_WIDTH_IN` (7.16 in, both columns), at :data:`STYLE`'s 300 dpi."""

from __future__ import annotations

import functools
from pathlib import Path

import matplotlib as mpl
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..errors import InputError


COLUMN_WIDTH_IN = 3.5   # one column of a two-column paper


PAGE_WIDTH_IN = 7.16    # both columns


#: rcParams every figure is made and saved with (column-width fonts, deterministic output).
STYLE = {
    "font.family": "DejaVu Sans",
    "font.size": 8,
    "axes.titlesize": 8,
    "axes.labelsize": 8,
    "xtick.labelsize": 7,
    "ytick.labelsize": 7,
    "legend.fontsize": 7,
    "legend.title_fontsize": 7,
    "figure.dpi": 100,
    "savefig.dpi": 300,
    "svg.hashsalt": "clio-reach",
    "svg.fonttype": "path",
    "pdf.fonttype": 42,
    "axes.grid": False,
    "image.cmap": "viridis",
}


SAVE_FORMATS = ("png", "pdf", "svg")


_METADATA = {
    "png": {"Software": None},
    "pdf": {"Creator": None, "Producer": None, "CreationDate": None},
    "svg": {"Creator": None, "Date": None},
}


_WALL_COLOR = "#c9d6e8"      # the rock face, as the paper's blue shading


_PILLAR_COLOR = "#b59a72"


def _figure(width_in: float, height_in: float) -> Figure:
    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _styled(func):
    """Build the figure under :data:`STYLE` (rcParams are read when artists are created)."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with mpl.rc_context(STYLE):
            return func(*args, **kwargs)

    return wrapper


def figure_format(path) -> str:
    """The format of a figure file by its extension (png, pdf, svg); InputError otherwise."""
    ext = Path(path).suffix.lower().lstrip(".")
    if ext not in SAVE_FORMATS:
        raise InputError("-o", str(path), "a file name ending in " + ", ".join("." + e for e in SAVE_FORMATS))
    return ext


def save_figure(fig: Figure, path) -> Path:
    """Write ``fig`` to ``path``; the format is the extension (.png, .pdf, .svg).  Metadata that
    would change from run to run (dates, versions) is left out.  Returns the path."""
    path = Path(path)
    ext = figure_format(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with mpl.rc_context(STYLE):
        fig.savefig(path, format=ext, metadata=_METADATA[ext])
    return path


def _num(v: float) -> str:
    """A number for a label, with a real minus sign (as on the tick labels)."""
    return f"{float(v):g}".replace("-", "\u2212")


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)
