"""clio-reach: one-jump reachability analysis for the CLIO rope-aided climbing robot.

Notation used throughout the package (SI units everywhere):

* World frame W: origin at the rope anchor, X out of the wall (the wall is the plane X = 0),
  Z up, Y completing a right-handed frame.  Positions in m, velocities in m/s.
* State ``x = (p, v)``: position ``p = (X, Y, Z)`` [m] of the point mass and its velocity
  ``v`` [m/s].  The rope length is ``l = |p|`` [m], its rate ``l_dot = p.v / |p|`` [m/s].
* Controls: the winch force ``Fr`` [N] along the rope (``-Fr_max <= Fr <= 0``: it only pulls
  in or brakes), piecewise constant on N equal intervals of ``[0, tf]``; the push impulse
  ``Fu = (Fun, Fut)`` [N] at lift-off, expressed in the lift-off frame ``(n, t)`` (n the unit
  surface normal at p0 pointing away from the surface, t the horizontal unit tangent), acting
  for the thrust duration ``Tth`` [s].
* ``tf`` [s] is the jump duration, ``K(tf)`` [J] the kinetic energy at landing.
"""

import os as _os

# The NLPs are small: native thread pools (OpenBLAS under MUMPS, OpenMP) only contend with the
# worker processes; measured: 44 ms per sweep target with one thread against 59 ms without.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

__version__ = "0.1.0"
