"""Turn a simulated log into OpenScene frame dicts (2 Hz) and render its sensors."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from prodrive.data.writer import write_camera_blob, write_lidar_blob
from prodrive.datatypes.enums import CAMERA_NAMES
from prodrive.geometry.polyline import PolylinePath
from prodrive.geometry.quaternion import quaternion_from_yaw
from prodrive.geometry.se2 import absolute_to_relative_poses, transform_points_to_frame
from prodrive.world.calibration import CameraCalibration, LidarConfig
from prodrive.world.camera_render import localize_surfaces, render_camera
from prodrive.world.lidar_sim import StaticStructure, simulate_lidar
from prodrive.world.scenario import LogWorld, hex_token
from prodrive.world.scenery import RenderBox, Scenery

STEPS_PER_FRAME = 5  # 10 Hz simulation -> 2 Hz frames
ANNOTATION_RANGE = 80.0  # [m] boxes annotated around the ego
FRAMES_PER_NUPLAN_SCENE = 40  # 20 s


def driving_command(route: PolylinePath, rear_xy: np.ndarray, lookahead: float = 20.0) -> np.ndarray:
    """OpenScene's command: the route point ``lookahead`` m ahead, in the frame of the current route pose.

    Returns:
        (4,) int one-hot (left, straight, right, unknown): lateral >= 2 m left, <= -2 m right.
    """
    s = float(route.project(rear_xy[None])[0][0])
    here = route.interpolate(s)
    ahead = route.interpolate(min(s + lookahead, route.length))
    y = float(absolute_to_relative_poses(here, ahead[None])[0, 1])
    cmd = np.zeros(4, dtype=np.int64)
    cmd[0 if y >= 2.0 else 2 if y <= -2.0 else 1] = 1
    return cmd


def _homogeneous(t: np.ndarray, yaw: float) -> np.ndarray:
    m = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    m[:2, :2] = [[c, -s], [s, c]]
    m[:3, 3] = t
    return m


def build_frames(
    rng: np.random.Generator,
    world: LogWorld,
    log_name: str,
    map_location: str,
    start_us: int,
    rig: dict[str, CameraCalibration],
    vehicle_name: str,
) -> list[dict]:
    """OpenScene frame dicts for every 2 Hz frame of ``world`` (sensor paths set, sensors not yet rendered)."""
    num_frames = world.num_steps // STEPS_PER_FRAME
    tokens = [hex_token(rng) for _ in range(num_frames)]
    scene_tokens = [hex_token(rng) for _ in range(num_frames // FRAMES_PER_NUPLAN_SCENE + 1)]
    log_token = hex_token(rng)
    e = world.ego_states
    yaw_rate = np.gradient(np.unwrap(e[:, 2]), 0.1)
    frames = []
    for f in range(num_frames):
        n = f * STEPS_PER_FRAME
        x, y, h, v, a = e[n]
        t_ego = np.array([x, y, 0.0])
        q = quaternion_from_yaw(h)
        ay = v * yaw_rate[n]
        tl = sorted((int(cid), bool(world.tile.is_red(cid, n * 0.1))) for cid in world.tile.lights)
        boxes, names, vel, inst, trk = [], [], [], [], []
        for tr in world.tracks:
            if not tr.valid[n]:
                continue
            tx, ty, th, tv = tr.xyhv[n]
            rel = absolute_to_relative_poses(np.array([x, y, h]), np.array([[tx, ty, th]]))[0]
            if np.hypot(rel[0], rel[1]) > ANNOTATION_RANGE:
                continue
            yaw_local = th - h  # the converter does not wrap box yaw (docs/data.md)
            boxes.append([rel[0], rel[1], tr.height / 2.0, tr.length, tr.width, tr.height, yaw_local])
            names.append(tr.category)
            vel.append([tv * np.cos(th - h), tv * np.sin(th - h), 0.0])
            inst.append(hex_token(rng))
            trk.append(tr.token)
        cams = {}
        for cam in CAMERA_NAMES:
            c = rig[cam]
            cams[cam] = {
                "data_path": f"{log_name}/{cam}/{tokens[f]}.jpg",
                "sensor2lidar_rotation": c.rotation.copy(),
                "sensor2lidar_translation": c.translation.copy(),
                "cam_intrinsic": c.intrinsics.copy(),
                "distortion": c.distortion.copy(),
            }
        ego2global = _homogeneous(t_ego, h)
        frames.append(
            {
                "token": tokens[f],
                "frame_idx": f % FRAMES_PER_NUPLAN_SCENE,
                "timestamp": int(start_us + f * 500_000),
                "log_name": log_name,
                "log_token": log_token,
                "scene_name": f"log-{f // FRAMES_PER_NUPLAN_SCENE:04d}-{log_name}",
                "scene_token": scene_tokens[f // FRAMES_PER_NUPLAN_SCENE],
                "map_location": map_location,
                "roadblock_ids": [str(r) for r in world.tile.route_roadblock_ids],
                "vehicle_name": vehicle_name,
                "can_bus": np.array([x, y, 0.0, *q, a, ay, 0.0, v, 0.0, 0.0, 0.0, 0.0, yaw_rate[n], 0.0, 0.0]),
                "lidar_path": f"{log_name}/MergedPointCloud/{tokens[f]}.pcd",
                "lidar2ego_translation": np.zeros(3),
                "lidar2ego_rotation": [1.0, 0.0, 0.0, 0.0],
                "ego2global_translation": t_ego,
                "ego2global_rotation": q,
                "ego_dynamic_state": [float(v), 0.0, float(a), float(ay)],
                "traffic_lights": tl,
                "driving_command": driving_command(world.route_path, np.array([x, y])),
                "cams": cams,
                "sample_prev": tokens[f - 1] if f > 0 else None,
                "sample_next": tokens[f + 1] if f + 1 < num_frames else None,
                "ego2global": ego2global,
                "lidar2ego": np.eye(4),
                "lidar2global": ego2global.copy(),
                "anns": {
                    "gt_boxes": np.asarray(boxes, dtype=np.float64).reshape(-1, 7),
                    "gt_names": np.asarray(names, dtype="<U16"),
                    "gt_velocity_3d": np.asarray(vel, dtype=np.float64).reshape(-1, 3),
                    "instance_tokens": inst,
                    "track_tokens": trk,
                },
            }
        )
    return frames


def frame_render_boxes(world: LogWorld, scenery: Scenery, n: int) -> list[RenderBox]:
    """Boxes of every participant within range plus the signal heads, ego frame, at step ``n``."""
    x, y, h = world.ego_states[n, :3]
    ego = np.array([x, y, h])
    out = []
    for tr in world.tracks:
        if not tr.valid[n]:
            continue
        rel = absolute_to_relative_poses(ego, tr.xyhv[n : n + 1, :3])[0]
        if np.hypot(rel[0], rel[1]) > ANNOTATION_RANGE:
            continue
        out.append(
            RenderBox(
                np.array([rel[0], rel[1], tr.height / 2.0]),
                float(rel[2]),
                (tr.length, tr.width, tr.height),
                tr.category,
                tr.color,
                bool(tr.braking[n]),
                int(tr.indicator[n]),
            )
        )
    return out + scenery.signal_boxes(world.tile, ego, n * 0.1)


def roadside_in_view(world: LogWorld, ego: np.ndarray, radius: float) -> tuple[StaticStructure, list[RenderBox]]:
    """The tile's roadside boxes within ``radius`` [m] of the rear-axle pose ``ego`` (3,), in the ego frame: for the
    LiDAR's height field (every box) and for the cameras (every box but the kerb, which the cameras see as a
    surface)."""
    rs = world.tile.roadside
    idx = rs.near(ego[:2], radius)
    if not len(idx):
        return StaticStructure(np.zeros((0, 4, 2)), np.zeros((0, 2)), np.zeros(0)), []
    corners = transform_points_to_frame(ego, rs.footprints[idx].reshape(-1, 2)).reshape(-1, 4, 2)
    local = absolute_to_relative_poses(ego, rs.pose[idx])
    boxes = [
        RenderBox(
            np.array([p[0], p[1], 0.5 * (z[0] + z[1])]),
            float(p[2]),
            (float(sz[0]), float(sz[1]), float(z[1] - z[0])),
            str(k),
            tuple(int(c) for c in rgb),
        )
        for p, sz, z, k, rgb in zip(local, rs.size[idx], rs.z[idx], rs.kind[idx], rs.color[idx])
        if k != "kerb"
    ]
    return StaticStructure(corners, rs.z[idx], rs.intensity[idx]), boxes


def render_sensors(
    rng: np.random.Generator,
    world: LogWorld,
    frames: list[dict],
    sensor_blobs_dir: Path,
    rig: dict[str, CameraCalibration],
    lidar: LidarConfig,
) -> None:
    """Render and write the 8 camera JPEGs and the merged point cloud of every frame."""
    scenery = Scenery(world.tile)
    for f, frame in enumerate(frames):
        n = f * STEPS_PER_FRAME
        ego = world.ego_states[n, :3]
        surfaces = scenery.visible_surfaces(ego[:2], 120.0)
        boxes = frame_render_boxes(world, scenery, n)
        structure, static_boxes = roadside_in_view(world, ego, lidar.max_range)
        local = localize_surfaces(ego, surfaces)
        for cam in CAMERA_NAMES:
            write_camera_blob(
                sensor_blobs_dir,
                frame["cams"][cam]["data_path"],
                render_camera(rig[cam], ego, local, static_boxes + boxes),
            )
        write_lidar_blob(
            sensor_blobs_dir, frame["lidar_path"], simulate_lidar(rng, lidar, ego, surfaces, boxes, structure)
        )
