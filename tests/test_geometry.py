"""routing.geometry: the rotation and pose helpers every module shares."""
import numpy as np
import pytest

from routing.geometry import pose_from, rot_axis, rot_x, rot_y, rot_z, rpy_to_matrix, with_rotation


@pytest.mark.parametrize("rot, axis", [(rot_x, 0), (rot_y, 1), (rot_z, 2)])
def test_rotations_are_right_handed_and_orthonormal(rot, axis):
    R = rot(np.pi / 2)
    e = np.eye(3)
    # a quarter turn about axis k takes axis k+1 to axis k+2 (x->y about z, y->z about x, ...)
    np.testing.assert_allclose(R @ e[(axis + 1) % 3], e[(axis + 2) % 3], atol=1e-15)
    np.testing.assert_allclose(R @ e[axis], e[axis], atol=0)
    a = 0.37
    np.testing.assert_allclose(rot(a) @ rot(a).T, np.eye(3), atol=1e-15)
    assert np.linalg.det(rot(a)) == pytest.approx(1.0)
    assert rot_axis("xyz"[axis], a).tobytes() == rot(a).tobytes()


def test_rot_axis_rejects_unknown_axis():
    with pytest.raises(ValueError, match="'x', 'y' or 'z'"):
        rot_axis("w", 0.1)


def test_rpy_is_z_y_x_product():
    r, p, y = 0.3, -0.8, 2.1
    np.testing.assert_allclose(rpy_to_matrix([r, p, y]), rot_z(y) @ rot_y(p) @ rot_x(r), atol=1e-15)


def test_pose_helpers():
    R, p = rot_z(0.4), np.array([0.1, -0.2, 0.3])
    T = pose_from(R, p)
    np.testing.assert_array_equal(T[:3, :3], R)
    np.testing.assert_array_equal(T[:3, 3], p)
    np.testing.assert_array_equal(T[3], [0, 0, 0, 1])
    T2 = with_rotation(T, rot_x(1.0))
    np.testing.assert_array_equal(T2[:3, :3], rot_x(1.0))
    np.testing.assert_array_equal(T2[:3, 3], p)
    np.testing.assert_array_equal(T[:3, :3], R)  # the input is not modified
