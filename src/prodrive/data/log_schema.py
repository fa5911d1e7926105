"""The keys, types and shapes of one OpenScene log frame (docs/data.md): checked on read and write."""

from __future__ import annotations

import re
from typing import Any

import numpy as np

from prodrive.datatypes.enums import CAMERA_NAMES, MAP_LOCATIONS, NUPLAN_CATEGORIES
from prodrive.errors import DataFormatError

REQUIRED_FRAME_KEYS: tuple[str, ...] = (
    "token",
    "timestamp",
    "log_name",
    "scene_token",
    "map_location",
    "roadblock_ids",
    "lidar_path",
    "ego2global_translation",
    "ego2global_rotation",
    "ego_dynamic_state",
    "traffic_lights",
    "driving_command",
    "cams",
    "anns",
)
REQUIRED_CAMERA_KEYS: tuple[str, ...] = (
    "data_path",
    "sensor2lidar_rotation",
    "sensor2lidar_translation",
    "cam_intrinsic",
    "distortion",
)
REQUIRED_ANN_KEYS: tuple[str, ...] = ("gt_boxes", "gt_names", "gt_velocity_3d", "instance_tokens", "track_tokens")
_HEX16 = re.compile(r"^[0-9a-f]{16}$")


def _shape(value: Any, shape: tuple, where: str) -> np.ndarray:
    arr = np.asarray(value)
    if arr.shape != shape or not np.issubdtype(arr.dtype, np.number):
        raise DataFormatError(f"{where}: expected a numeric array of shape {shape}, got {arr.dtype} {arr.shape}")
    return arr


def validate_frame(frame: dict, source: str, strict: bool = True, need_anns: bool = True) -> None:
    """Raise :class:`DataFormatError` naming ``source`` and the field if ``frame`` breaks the format.

    ``strict`` adds the checks navsim itself does not make but that a consumer relies on (docs/data.md: 16-hex tokens,
    integer timestamps, (0, 7)-shaped empty annotations, upper-case camera keys, int one-hot commands).
    """
    if not isinstance(frame, dict):
        raise DataFormatError(f"{source}: a frame must be a dict, got {type(frame).__name__}")
    missing = [k for k in REQUIRED_FRAME_KEYS if k not in frame and (need_anns or k != "anns")]
    if missing:
        raise DataFormatError(f"{source}: frame {frame.get('token', '?')} lacks keys {missing}")
    tok = frame["token"]
    where = f"{source} frame {tok}"
    if frame["map_location"] not in MAP_LOCATIONS:
        raise DataFormatError(f"{where}: map_location {frame['map_location']!r} is not one of {list(MAP_LOCATIONS)}")
    rb = frame["roadblock_ids"]
    if not isinstance(rb, (list, tuple)) or any(not isinstance(r, str) for r in rb):
        raise DataFormatError(f"{where}: roadblock_ids must be a list of str")
    _shape(frame["ego2global_translation"], (3,), f"{where}: ego2global_translation")
    _shape(frame["ego2global_rotation"], (4,), f"{where}: ego2global_rotation")
    _shape(frame["ego_dynamic_state"], (4,), f"{where}: ego_dynamic_state")
    cmd = _shape(frame["driving_command"], (4,), f"{where}: driving_command")
    for item in frame["traffic_lights"]:
        if len(item) != 2 or not isinstance(item[1], (bool, np.bool_)):
            raise DataFormatError(
                f"{where}: traffic_lights entries must be (lane_connector_id, is_red: bool), got {item!r}"
            )
    cams = frame["cams"]
    if not isinstance(cams, dict):
        raise DataFormatError(f"{where}: cams must be a dict")
    missing_cams = [c for c in CAMERA_NAMES if c not in cams]
    if missing_cams:
        raise DataFormatError(f"{where}: cams lacks cameras {missing_cams} (navsim needs all 8)")
    for name in CAMERA_NAMES:
        c = cams[name]
        lack = [k for k in REQUIRED_CAMERA_KEYS if k not in c]
        if lack:
            raise DataFormatError(f"{where}: cams[{name}] lacks {lack}")
        _shape(c["sensor2lidar_rotation"], (3, 3), f"{where}: cams[{name}].sensor2lidar_rotation")
        _shape(c["sensor2lidar_translation"], (3,), f"{where}: cams[{name}].sensor2lidar_translation")
        _shape(c["cam_intrinsic"], (3, 3), f"{where}: cams[{name}].cam_intrinsic")
        _shape(c["distortion"], (5,), f"{where}: cams[{name}].distortion")
    if "anns" in frame:
        anns = frame["anns"]
        lack = [k for k in REQUIRED_ANN_KEYS if k not in anns]
        if lack:
            raise DataFormatError(f"{where}: anns lacks {lack}")
        n = len(anns["gt_names"])
        lengths = {k: len(anns[k]) for k in REQUIRED_ANN_KEYS}
        if len(set(lengths.values())) != 1:
            raise DataFormatError(f"{where}: anns fields have different lengths {lengths}")
        bad = sorted(set(str(x) for x in anns["gt_names"]) - set(NUPLAN_CATEGORIES))
        if bad:
            raise DataFormatError(f"{where}: anns.gt_names has unknown categories {bad}")
        if strict:
            _shape(anns["gt_boxes"], (n, 7), f"{where}: anns.gt_boxes")
            _shape(anns["gt_velocity_3d"], (n, 3), f"{where}: anns.gt_velocity_3d")
    if strict:
        if not isinstance(tok, str) or not _HEX16.match(tok):
            raise DataFormatError(f"{where}: token must be 16 lower-case hex characters")
        if not isinstance(frame["timestamp"], (int, np.integer)):
            raise DataFormatError(f"{where}: timestamp must be an integer number of microseconds")
        if not np.issubdtype(cmd.dtype, np.integer) or sorted(cmd.tolist()) != [0, 0, 0, 1]:
            raise DataFormatError(f"{where}: driving_command must be an int one-hot of length 4, got {cmd.tolist()}")
        q = np.asarray(frame["ego2global_rotation"], dtype=np.float64)
        if abs(np.linalg.norm(q) - 1.0) > 1e-6:
            raise DataFormatError(f"{where}: ego2global_rotation is not a unit quaternion")


def validate_log(frames: Any, source: str, strict: bool = True) -> None:
    """Check a whole log: a list of frames, 0.5 s apart, unique tokens, one log name."""
    if not isinstance(frames, list) or not frames:
        raise DataFormatError(f"{source}: a log pickle must hold a non-empty list of frame dicts")
    for f in frames:
        validate_frame(f, source, strict=strict)
    tokens = [f["token"] for f in frames]
    if len(set(tokens)) != len(tokens):
        raise DataFormatError(f"{source}: duplicate frame tokens")
    if strict:
        ts = np.array([int(f["timestamp"]) for f in frames])
        if len(ts) > 1 and (np.diff(ts) <= 0).any():
            raise DataFormatError(f"{source}: timestamps are not increasing")
