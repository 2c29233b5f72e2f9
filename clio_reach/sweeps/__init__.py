"""Many jumps: a sweep of a config's target grid for every mu, stored as a Parquet dataset.
The orchestration entry is :func:`clio_reach.sweeps.run.run` (sweep, study, refine, grow,
resume: what ``clio-reach sweep`` and :func:`clio_reach.sweep` call); the sweep itself
(:mod:`~clio_reach.sweeps.runner`: chains of warm-started targets, :mod:`~clio_reach.sweeps.chains`,
dispatched to workers, :mod:`~clio_reach.sweeps.dispatch`, :mod:`~clio_reach.sweeps.workers`),
the frontier's refinement (:mod:`~clio_reach.sweeps.refine`), growing the grid
(:mod:`~clio_reach.sweeps.grow`), studies over a config field (:mod:`~clio_reach.sweeps.study`),
the store and its dataset format (:mod:`~clio_reach.sweeps.store`, :mod:`~clio_reach.sweeps.dataset`; the rounding that names a target is
:mod:`clio_reach.keys`)
the summaries (:mod:`~clio_reach.sweeps.summary`), and the jump graph of a wall
(:mod:`~clio_reach.sweeps.graph`: every jump between landing patches, grown outward from each
lift-off node) with its routes (:mod:`~clio_reach.sweeps.route`: exact shortest paths, k-jump
maps; :mod:`~clio_reach.sweeps.route_replay`: a route replayed end to end).  Uses :mod:`clio_reach.config` and below.
"""
