"""Tactile in-hand 3-D DLO pose estimation from two GelSight Minis (paper Sec. III-B).

Pure numpy/scipy/OpenCV; never imports MuJoCo or the simulation. See docs/tactile.md.
"""

from routing.tactile.estimator import TactileEstimate, TactileEstimator
from routing.tactile.params import TactileParams

__all__ = ["TactileEstimate", "TactileEstimator", "TactileParams"]
