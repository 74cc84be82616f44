"""The controller's reuse of equal objectives and of a repeated IK solve changes no number."""

from __future__ import annotations

import numpy as np

from routing.backend import create_backend


def _controller():
    from skills.controller import ArmHandController

    bundle = create_backend("sim", tactile="placeholder")
    return ArmHandController(bundle.backend), bundle


def test_equal_arguments_give_the_same_objectives_and_the_same_solution():
    ctl, bundle = _controller()
    try:
        c = ctl.centre_w()
        R = ctl.fk()["palm_lower"][:3, :3]
        a = ctl.v_objectives(c, R, 0.3, 0.0, 0.1)
        b = ctl.v_objectives(c.copy(), R.copy(), 0.3, 0.0, 0.1)
        assert all(x is y for x, y in zip(a, b, strict=True))
        other = ctl.v_objectives(c + [0.0, 0.0, 0.001], R, 0.3, 0.0, 0.1)
        assert other[1] is not a[1]  # the tip target moved: a new objective
        assert other[2] is a[2]  # the tips' poses in H did not change
        np.testing.assert_allclose(other[1].target[:3, 3] - a[1].target[:3, 3],
                                   [0.0, 0.0, 0.001], atol=1e-15)
        q0 = ctl.q_target_rad.copy()
        q1 = ctl.solve(a, q0)
        q2 = ctl.solve(b, q0)  # the memo: same objects, same warm start
        from routing.ik import solve

        fresh = solve(ctl.kin, q0, ctl.v_objectives(c, R, 0.3, 0.0, 0.1), method=ctl.method,
                      bounds=ctl.bounds).q_rad
        assert q1.tobytes() == q2.tobytes() == fresh.tobytes()
        assert q2 is not q1  # callers get their own array
        q3 = ctl.solve(a, q1)  # another warm start: solved again
        assert np.abs(q3 - q0).max() > 0
    finally:
        bundle.backend.close()
