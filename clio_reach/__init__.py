"""clio-reach: one-jump reachability analysis for the CLIO rope-aided climbing robot.

Notation used throughout the package (SI units everywhere):

* World frame W: origin at the (first) rope anchor, X out of the wall (the wall is the plane
  X = 0), Z up, Y completing a right-handed frame.  Positions in m, velocities in m/s.
* State ``x = (p, v)``: position ``p = (X, Y, Z)`` [m] of the point mass and its velocity
  ``v`` [m/s].  Rope k runs to the anchor ``a_k``; its length is ``l_k = |p - a_k|`` [m], its
  rate ``l_dot_k = (p - a_k).v / l_k`` [m/s] (one anchor at the origin: ``l = |p|``).
* Controls: the winch forces ``Fr_k`` [N] along the ropes (``-Fr_max,k <= Fr_k <= -Fr_min,k
  <= 0``: they only pull in or brake), piecewise constant on N equal intervals of ``[0, tf]``;
  the push ``Fu = (Fun, Fut)`` [N] (``(Fun, Fut, Fub)`` for the 3-D push) at lift-off, expressed
  in the lift-off frame ``(n, t)`` (n the unit surface normal at p0 pointing away from the
  surface, t the horizontal unit tangent) or in the authors' rotating rope frame, acting for the
  thrust duration ``Tth`` [s] (see :mod:`clio_reach.physics.leg` for the pulses).
* ``tf`` [s] is the jump duration, ``K(tf)`` [J] the kinetic energy at landing.

Python API (imported on first use, so ``import clio_reach`` stays cheap)::

    import clio_reach
    cfg = clio_reach.load_config("configs/paper.toml")        # a Config (TOML checked)
    plan = clio_reach.plan_jump(cfg, (1.5, 0.5, -14.0))       # one jump: Plan, plan.verified
    clio_reach.sweep(cfg, "results/paper", jobs=2)            # the engine of `clio-reach sweep`
    df = clio_reach.load_results("results/paper", columns=["winch_energy_J"], status="reachable")
    clio_reach.summarise("results/paper")                     # the table of `clio-reach summary`
    clio_reach.graph("configs/routes-paper.toml", "results/routes-paper")  # `clio-reach graph`
    r = clio_reach.route("results/routes-paper", (0.0, -8.0), (1.0, -10.0))  # `clio-reach route`
    fig = clio_reach.plot_map(df, mu=0.7)                     # the figure of `clio-reach plot map`
    fig = clio_reach.plot_plan(plan, cfg)                     # the figure of `clio-reach plot jump`

Figures (each returns a matplotlib Figure; ``rows``: a DataFrame of :func:`load_results`):
``plot_map``, ``plot_side``, ``plot_slices``, ``plot_miss``, ``plot_mu_threshold``,
``plot_volume``, ``plot_wall`` (targets on a wall), ``plot_plan`` (one jump).

``Planner`` (build once, plan many; ``clio_reach.config.make_planner(cfg)`` builds one from a
config), ``STATUSES`` (the verdicts, :mod:`clio_reach.status`).
"""

import os as _os

# The NLPs are small: native thread pools (OpenBLAS under MUMPS, OpenMP) only contend with the
# worker processes; measured: 44 ms per sweep target with one thread against 59 ms without.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

__version__ = "0.2.0"

# name -> (module, attribute) of the public API, imported on first access (PEP 562)
_API = {
    "load_config": ("config", "load_config"),
    "Config": ("config", "Config"),
    "Planner": ("jump.planner", "Planner"),
    "Plan": ("jump.planner", "Plan"),
    "plan_jump": ("api", "plan_jump"),
    "sweep": ("api", "sweep"),
    "grow": ("api", "grow"),
    "summarise": ("api", "summarise"),
    "graph": ("api", "graph"),
    "route": ("api", "route"),
    "load_results": ("sweeps.store", "load_results"),
    "STATUSES": ("status", "STATUSES"),
    # figures (matplotlib Figures, the functions `clio-reach plot ...` draws with)
    "plot_plan": ("report.plot_jump", "plot_plan"),
    "plot_map": ("report.plot_maps", "plot_map"),
    "plot_side": ("report.plot_maps", "plot_side"),
    "plot_slices": ("report.plot_maps", "plot_slices"),
    "plot_miss": ("report.plot_fields", "plot_miss"),
    "plot_mu_threshold": ("report.plot_fields", "plot_mu_threshold"),
    "plot_volume": ("report.plot_volume", "plot_volume"),
    "plot_wall": ("report.wall_maps", "plot_wall"),
}
__all__ = ["__version__", *_API]


def __getattr__(name):
    if name in _API:
        import importlib

        module, attr = _API[name]
        value = getattr(importlib.import_module(f"{__name__}.{module}"), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_API))
