"""vismanip: vision-guided manipulation of moving and unknown objects.

Layers (see docs/DESIGN.md): core (spatial, types, errors, config, runtime) <- algorithms
(camera, vision, features, servo, estimation, robot, planning) <- sim and skills (siblings);
tasks (one module per task kind) on sim; bench on tasks and skills <- commands <- cli. Only
:mod:`vismanip.sim` and :mod:`vismanip.tasks` import MuJoCo.
"""

__version__ = "0.1.0"
