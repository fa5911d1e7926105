"""Geometry kernels: SE(2) transforms, angles, boxes and polylines (numpy, batch-polymorphic).

Reserved dimension letters used in shape comments throughout prodrive:
B batch, K proposals, T future waypoints, Th history frames, A agents, M map elements,
P points per polyline/polygon, N world-model iterations, D model width, C channels, V camera views,
H, W image or BEV grid, Q queries.
"""

from prodrive.geometry.angles import unwrap_angles as unwrap_angles
from prodrive.geometry.angles import wrap_angle as wrap_angle
from prodrive.geometry.boxes import box_corners as box_corners
from prodrive.geometry.polyline import PolylinePath as PolylinePath
from prodrive.geometry.quaternion import quaternion_from_yaw as quaternion_from_yaw
from prodrive.geometry.quaternion import yaw_from_quaternion as yaw_from_quaternion
from prodrive.geometry.se2 import absolute_to_relative_poses as absolute_to_relative_poses
from prodrive.geometry.se2 import relative_to_absolute_poses as relative_to_absolute_poses
from prodrive.geometry.se2 import transform_points_from_frame as transform_points_from_frame
from prodrive.geometry.se2 import transform_points_to_frame as transform_points_to_frame
