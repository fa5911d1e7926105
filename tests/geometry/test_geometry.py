import numpy as np
import pytest

from prodrive.geometry.angles import wrap_angle
from prodrive.geometry.boxes import box_corners
from prodrive.geometry.polyline import PolylinePath
from prodrive.geometry.quaternion import quaternion_from_yaw, rotation_matrix_from_quaternion, yaw_from_quaternion
from prodrive.geometry.se2 import (
    absolute_to_relative_poses,
    relative_to_absolute_poses,
    transform_points_from_frame,
    transform_points_to_frame,
)


@pytest.mark.parametrize("prefix", [(), (3,), (2, 4)])
def test_relative_then_absolute_is_identity_for_any_batch_prefix(prefix):
    rng = np.random.default_rng(0)
    origin = rng.normal(size=prefix + (3,)) * [100, 100, 3]
    poses = rng.normal(size=prefix + (5, 3)) * [50, 50, 3]
    rel = absolute_to_relative_poses(origin, poses)
    assert rel.shape == prefix + (5, 3)
    back = relative_to_absolute_poses(origin, rel)
    np.testing.assert_allclose(back[..., :2], poses[..., :2], atol=1e-9)
    np.testing.assert_allclose(wrap_angle(back[..., 2] - poses[..., 2]), 0.0, atol=1e-12)


def test_relative_pose_of_a_point_ahead_is_on_the_x_axis():
    origin = np.array([10.0, 5.0, np.pi / 2])
    rel = absolute_to_relative_poses(origin, np.array([[10.0, 8.0, np.pi / 2]]))
    np.testing.assert_allclose(rel, [[3.0, 0.0, 0.0]], atol=1e-12)


def test_point_transforms_round_trip():
    origin = np.array([1.0, -2.0, 0.7])
    pts = np.random.default_rng(1).normal(size=(7, 2))
    np.testing.assert_allclose(
        transform_points_from_frame(origin, transform_points_to_frame(origin, pts)), pts, atol=1e-12
    )


def test_quaternion_yaw_round_trip_and_rotation_matrix():
    yaw = np.linspace(-3.1, 3.1, 9)
    q = quaternion_from_yaw(yaw)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0)
    np.testing.assert_allclose(yaw_from_quaternion(q), yaw, atol=1e-12)
    R = rotation_matrix_from_quaternion(q[2])
    np.testing.assert_allclose(
        R[:2, :2], [[np.cos(yaw[2]), -np.sin(yaw[2])], [np.sin(yaw[2]), np.cos(yaw[2])]], atol=1e-12
    )


def test_box_corners_follow_navsim_order_front_left_first():
    c = box_corners(0.0, 0.0, 0.0, 4.0, 2.0)
    np.testing.assert_allclose(c, [[2, 1], [-2, 1], [-2, -1], [2, -1]])
    assert box_corners(np.zeros((2, 3)), 0, 0, 4, 2).shape == (2, 3, 4, 2)


def test_polyline_interpolate_and_project():
    path = PolylinePath.from_points(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]))
    assert path.length == pytest.approx(20.0)
    np.testing.assert_allclose(path.interpolate(15.0), [10.0, 5.0, np.pi / 2])
    s, lat = path.project(np.array([[5.0, 1.0], [11.0, 7.0]]))
    np.testing.assert_allclose(s, [5.0, 17.0])
    np.testing.assert_allclose(lat, [1.0, -1.0])
