"""``intercept-blur`` and ``intercept-two-frame``: intercepting a thrown object with the CRS
CataLyst-5 from RGB-D frames (papers/004, Haselirad's thesis, Ch. II-IV).

Both skills see one fixed, calibrated RGB-D camera (the Kinect) and the arm's joint states,
and move the arm by :class:`~vismanip.runtime.JointCommand` ``(q, qd)`` samples of their joint
trajectories (the lab's limit filter then applies the arm's limits and counts what it clips).
Per frame they find the object in depth (:mod:`.perception`); ``intercept-blur`` measures the
first frame's motion blur and moves at once, re-planning on the second frame; ``intercept-two-
frame`` moves after the second frame (:mod:`.interceptors`). The velocity estimates and the
working-volume prior are in :mod:`.velocity`, the arm's planning in :mod:`.planning`, the
options in :mod:`.config`, the changing state of an episode in :mod:`.state`.

Where the thesis leaves a choice, the docstring beside the code says which we made: the sign
of the blur (:class:`~.velocity.VolumePrior`), the sigmoid acceleration and the pass-through
motion (:mod:`.planning`), theta (:meth:`BlurInterceptor._measure_blur`), targets outside the
joint ranges (:func:`~.planning.aim_point`), the rendezvous (:class:`~.interceptors._Interceptor`).
"""

from .config import InterceptSkillConfig, lab_blur_config
from .interceptors import BlurInterceptor, TwoFrameInterceptor
from .planning import PassThroughProfile, nearest_reachable, planning_spec
from .state import InterceptState

__all__ = [
    "InterceptSkillConfig",
    "BlurInterceptor",
    "TwoFrameInterceptor",
    "InterceptState",
    "lab_blur_config",
    "nearest_reachable",
    "planning_spec",
    "PassThroughProfile",
]
