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
PAD_IN = 0.03   # the margin [in] around what a saved figure draws


_METADATA = {
    "png": {"Software": None},
    "pdf": {"Creator": None, "Producer": None, "CreationDate": None},
    "svg": {"Creator": None, "Date": None},
}


_WALL_COLOR = "#c9d6e8"      # the rock face, as the paper's blue shading


_PILLAR_COLOR = "#b59a72"


def new_figure(width_in: float, height_in: float) -> Figure:
    """An empty figure of ``width_in`` x ``height_in`` [in], constrained layout, Agg canvas."""
    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


_figure = new_figure   # the report modules' name for it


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
    would change from run to run (dates, versions) is left out.  The page is cropped to what is
    drawn (a margin of :data:`PAD_IN`): no empty band where an equal-scale panel leaves room, and
    nothing cut off.  Returns the path."""
    path = Path(path)
    ext = figure_format(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with mpl.rc_context(STYLE):
        fig.savefig(path, format=ext, metadata=_METADATA[ext], bbox_inches="tight", pad_inches=PAD_IN)
    return path


def _num(v: float) -> str:
    """A number for a label, with a real minus sign (as on the tick labels)."""
    return f"{float(v):g}".replace("-", "\u2212")


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def text_width_in(text: str, fontsize: float) -> float:
    """Width [in] of one line of ``text`` in the house font at ``fontsize`` [pt] (the glyphs'
    advance, as the renderer lays them out; no figure needed)."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import TextToPath

    prop = FontProperties(family=STYLE["font.family"], size=fontsize)
    return max((TextToPath().get_text_width_height_descent(line, prop, ismath=False)[0] / 72.0
                for line in text.split("\n")), default=0.0)


def fit_lines(lead: str, parts, width_in: float, fontsize: float, sep: str = "; ") -> str:
    """``lead`` followed by ``parts`` joined by ``sep``, broken into lines (between parts only, so a
    part such as "Y = −16, 16 m" stays whole) that are at most ``width_in`` [in] wide where they
    can be: a title that fits its axes instead of running over the next panel or off the figure."""
    lines, cur = [], lead.rstrip()
    for i, p in enumerate(parts):
        joined = f"{cur}{sep if i else ' '}{p}" if cur else p
        if cur and text_width_in(joined, fontsize) > width_in:
            lines.append(cur + (sep.rstrip() if i else ""))
            cur = p
        else:
            cur = joined
    return "\n".join(lines + [cur])
