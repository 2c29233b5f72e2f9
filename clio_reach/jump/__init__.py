"""One jump: the OCP and its transcriptions (:mod:`~clio_reach.jump.ocp`, the stage-wise NLP of
:mod:`~clio_reach.jump.stages`), its solvers (:mod:`~clio_reach.jump.solver`, compiled
derivatives :mod:`~clio_reach.jump.compiled`, hard limits :mod:`~clio_reach.jump.hard_limit`),
initial guesses and warm starts (:mod:`~clio_reach.jump.guess`,
:mod:`~clio_reach.jump.sensitivity`), the replay and its verification
(:mod:`~clio_reach.jump.simulate`, :mod:`~clio_reach.jump.fast_replay`), the planner that
ties them together (:mod:`~clio_reach.jump.planner`) and the check of a plan file
(:mod:`~clio_reach.jump.plan_check`).  Built on :mod:`clio_reach.physics` only.
"""
