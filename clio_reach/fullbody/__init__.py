"""Full-body check: planned jumps replayed open loop on the 9-DoF CLIO robot in MuJoCo.

The paper validates its plans on the complete robot in Gazebo; this sub-package does the same in
MuJoCo (``pip install 'clio-reach[fullbody]'``; mujoco is imported lazily, so the package imports
without it).

* :mod:`.mjcf` -- the MJCF model generated from :class:`FullBodyParams` (masses, inertias, leg),
  with the wall plane (friction mu) and the scene's pillar as a convex mesh;
* :mod:`.controller` -- the paper's state machine (leg orientation, thrust with
  ``tau_leg = h_leg - J_leg^T F_c``, flight with the planned Fr(t)) and :func:`run_plan`;
* :mod:`.validate` -- :func:`validate_plan` (landing errors, jump length, %), the validation figure,
  plan files and dataset rows;
* the ``validate`` click command is :mod:`clio_reach.cli.fullbody`.

Example::

    from clio_reach.fullbody import validate_plan
    v = validate_plan(plan_dict)          # plan_dict = Plan.as_dict() / 'solve --json'
    v.landing_error_m, v.error_pct, v.as_dict()
"""

from .controller import ControllerSettings, FullBodyRun, run_plan
from .mjcf import JOINTS, FullBodyParams, build_mjcf, load_model, model_summary
from .validate import Validation, load_plans, paper_scene, plan_from_row, validate_plan, validation_figure

__all__ = ["ControllerSettings", "FullBodyParams", "FullBodyRun", "JOINTS", "Validation", "build_mjcf",
           "load_model", "load_plans", "model_summary", "paper_scene", "plan_from_row", "run_plan",
           "validate_plan", "validation_figure"]
