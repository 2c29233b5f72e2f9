"""The physics of a jump, free of any solver: the point-mass robot on its ropes
(:mod:`~clio_reach.physics.model`), the leg's push (:mod:`~clio_reach.physics.leg`), the wall,
its obstacles and the landing rule (:mod:`~clio_reach.physics.scene`), rock walls as height maps
(:mod:`~clio_reach.physics.heightmap`), targets on a surface (:mod:`~clio_reach.physics.targets`)
and the conservative out-of-reach test (:mod:`~clio_reach.physics.reach_bound`).  The bottom
layer: it imports no other subpackage.
"""
