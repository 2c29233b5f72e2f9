"""Figures of sweeps and plans: reachable-region maps, side views, Z slices, the friction study
and the trajectory/validation figure of one jump (paper, Section IV).

This module is the public face of the figure code, split by responsibility:
:mod:`.plot_style` (sizes, rcParams, saving), :mod:`.plot_data` (rows prepared for a view),
:mod:`.plot_draw` (shared artists), :mod:`.plot_maps` (top/side/slice views),
:mod:`.plot_outlines` (region outlines), :mod:`.plot_study` (friction study),
:mod:`.plot_jump` (one jump).

Every function here is pure: it takes a sweep DataFrame (the rows of
:func:`clio_reach.sweeps.store.load_results`: one row per (mu, target)) or a plan dict (the
``solve --json`` object of :meth:`clio_reach.jump.planner.Plan.as_dict`) and returns a
:class:`matplotlib.figure.Figure` on an Agg canvas.  pyplot is never imported, so no global
figure state is created or leaked; :func:`save_figure` writes PNG, PDF or SVG by the file's
extension with fixed metadata, so the same data gives the same bytes.

Conventions (world frame of :mod:`clio_reach`: anchor at the origin, X out of the wall, Z up; SI):

* **Top view** (map, slices): seen from above, Z towards the reader.  Y runs to the right and X
  downwards, so the wall line X = 0 is at the top and the reachable region (a few metres out
  of the wall, up to ten metres wide) fits a column.  Both axes have the same scale.
* **Side view**: seen from the front of the wall (from +X), Y to the right, Z up.
* **Combination over a projected axis**: several targets project onto one point of a view
  (in the top view, the Z levels of one (X, Y)).  One marker is drawn per point: a point is
  *reachable* when at least one of its targets is, and its colour is the ``combine``
  aggregate (default ``min``: e.g. the lowest winch energy over Z) of the colour column over
  its reachable targets.  A point with no reachable target is drawn faintly with the best
  status among its targets, in the order of :data:`clio_reach.status.STATUSES`.  With
  ``color="miss_distance_m"`` the not-reached points are coloured instead, by the aggregate
  of the miss distance of their best plans, and reachable points are plain black dots.
  The title says which aggregate was used.
* **Friction boundary**: the directions n +- mu t of the lift-off frame (the stored ``normal``
  and ``tangent``), drawn from p0 as red lines, projected onto the view.
* **Reachable area** (:func:`friction_summary`): the area [m^2] of the union of the grid cells
  of the distinct reachable (X, Y) points.  The cell of a grid point is its Voronoi cell on
  the grid lines of the dataset (all targets tried, of every mu): a grid line's cell width is
  half the distance from its neighbour below to its neighbour above, and the outermost lines
  get the full spacing to their one neighbour.  On a uniform grid this is the number of
  distinct reachable (X, Y) points times dX dY.  :func:`plot_map` with ``overlay=True`` draws
  the outline of exactly these cells.
"""

from .plot_data import (COLOR_LABELS, COMBINE, KEY_DECIMALS, NOT_REACHED, STATUSES, combine_points,
                        data_mus, grid_widths, lift_off, select_mu, z_bands)
from .plot_jump import PLAN_KEYS, plot_jump, replay_for_plot, validation_error
from .plot_maps import plot_map, plot_side, plot_slices
from .plot_outlines import reachable_outline
from .plot_study import friction_summary, plot_friction, summary_markdown
from ..sweeps.summary import summarise
from .plot_style import COLUMN_WIDTH_IN, PAGE_WIDTH_IN, SAVE_FORMATS, STYLE, figure_format, save_figure

__all__ = ["COLOR_LABELS", "COMBINE", "KEY_DECIMALS", "NOT_REACHED", "STATUSES", "combine_points", "data_mus",
           "grid_widths", "lift_off", "select_mu", "z_bands", "PLAN_KEYS", "plot_jump", "replay_for_plot",
           "validation_error", "plot_map", "plot_side", "plot_slices", "reachable_outline", "friction_summary",
           "plot_friction", "summary_markdown", "summarise", "COLUMN_WIDTH_IN", "PAGE_WIDTH_IN", "SAVE_FORMATS", "STYLE",
           "figure_format", "save_figure"]
