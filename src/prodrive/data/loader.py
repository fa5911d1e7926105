"""The scene loader: windows of log frames selected by a SceneFilter, built into Scenes and AgentInputs.

Follows navsim/common/dataloader.py@v1.1 (``filter_scenes``, ``SceneLoader``) with three deliberate differences:
log files are visited in sorted order (navsim: filesystem order, so ``max_scenes`` picks an arbitrary subset),
filter tokens / log names that match nothing are errors (navsim drops them silently), and files other than
``*.pkl`` in the log folder are errors (navsim crashes unpickling them).
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np

from prodrive.data.images import read_jpeg
from prodrive.data.log_schema import REQUIRED_FRAME_KEYS, validate_frame
from prodrive.data.pcd import read_pcd
from prodrive.data.pickle_io import load_pickle
from prodrive.data.scene_filter import SceneFilter
from prodrive.datatypes.annotations import Annotations
from prodrive.datatypes.ego import EgoStatus
from prodrive.datatypes.enums import CAMERA_NAMES
from prodrive.datatypes.scene import AgentInput, Frame, Scene, SceneMetadata, relative_ego_statuses
from prodrive.datatypes.sensors import Camera, Cameras, Lidar, SensorConfig
from prodrive.errors import DataFormatError, SceneNotFoundError
from prodrive.geometry.quaternion import yaw_from_quaternion


def list_log_files(navsim_log_path: Path) -> list[Path]:
    """Sorted ``*.pkl`` files of a log folder; anything else there is an error."""
    if not navsim_log_path.is_dir():
        raise FileNotFoundError(f"log folder not found: {navsim_log_path}")
    entries = sorted(navsim_log_path.iterdir())
    other = [p.name for p in entries if p.suffix != ".pkl" or not p.is_file()]
    if other:
        raise DataFormatError(f"{navsim_log_path}: the log folder must hold only .pkl files, found {other[:5]}")
    return entries


def scene_windows(frames: object, scene_filter: SceneFilter, source: str) -> list[tuple[str, list[dict]]]:
    """(token, window) of every window of one log the filter keeps (before token / max_scenes selection)."""
    if not isinstance(frames, list):
        raise DataFormatError(f"{source}: a log pickle must hold a list of frame dicts, got {type(frames).__name__}")
    n, hist = scene_filter.num_frames, scene_filter.num_history_frames
    out = []
    for i in range(0, len(frames), scene_filter.frame_interval):
        window = frames[i : i + n]
        if len(window) < n:
            break
        cur = window[hist - 1]
        if not isinstance(cur, dict) or "token" not in cur or "roadblock_ids" not in cur:
            raise DataFormatError(f"{source}: frame {i + hist - 1} lacks 'token' or 'roadblock_ids'")
        if scene_filter.has_route and len(cur["roadblock_ids"]) == 0:
            continue
        out.append((cur["token"], window))
    return out


def filter_scenes(navsim_log_path: Path, scene_filter: SceneFilter) -> tuple[dict[str, list[dict]], dict[str, Path]]:
    """Token -> frame window for every scene the filter selects, and token -> source pickle."""
    files = list_log_files(Path(navsim_log_path))
    if scene_filter.log_names is not None:
        wanted = set(scene_filter.log_names)
        missing = sorted(wanted - {p.stem for p in files})
        if missing:
            raise SceneNotFoundError(
                f"{navsim_log_path}: scene filter names {len(missing)} logs without a pickle, e.g. {missing[:3]}"
            )
        files = [p for p in files if p.stem in wanted]
    wanted_tokens = set(scene_filter.tokens) if scene_filter.tokens is not None else None
    scenes: dict[str, list[dict]] = {}
    sources: dict[str, Path] = {}
    for path in files:
        frames = load_pickle(path)
        for token, window in scene_windows(frames, scene_filter, str(path)):
            if wanted_tokens is not None and token not in wanted_tokens:
                continue
            if token in scenes:
                raise DataFormatError(f"{path}: scene token {token} occurs twice (also in {sources[token].name})")
            scenes[token] = window
            sources[token] = path
            if scene_filter.max_scenes is not None and len(scenes) >= scene_filter.max_scenes:
                return scenes, sources
    if wanted_tokens is not None:
        missing = sorted(wanted_tokens - set(scenes))
        if missing and scene_filter.max_scenes is None:
            raise SceneNotFoundError(
                f"{navsim_log_path}: {len(missing)} filter tokens are not scenes of this split, e.g. {missing[:3]}"
            )
    return scenes, sources


def ego_status_from_frame(frame: dict) -> EgoStatus:
    """Global ego status of a frame: rear-axle pose from ego2global, local dynamics from ego_dynamic_state."""
    t = np.asarray(frame["ego2global_translation"], dtype=np.float64)
    yaw = float(yaw_from_quaternion(np.asarray(frame["ego2global_rotation"], dtype=np.float64)))
    dyn = np.asarray(frame["ego_dynamic_state"], dtype=np.float32)
    return EgoStatus(
        ego_pose=np.array([t[0], t[1], yaw], dtype=np.float64),
        ego_velocity=dyn[:2].copy(),
        ego_acceleration=dyn[2:4].copy(),
        driving_command=np.asarray(frame["driving_command"]),
        in_global_frame=True,
    )


def cameras_from_frame(frame: dict, sensor_blobs_path: Path, sensor_names: list[str]) -> Cameras:
    """Cameras of a frame; only the requested ones are read from disk (navsim ``Cameras.from_camera_dict``)."""
    out: dict[str, Camera] = {}
    known = {c.lower() for c in CAMERA_NAMES}
    for key, cam in frame["cams"].items():
        name = key.lower()
        if name not in known:
            raise DataFormatError(f"frame {frame['token']}: unknown camera {key!r}; expected {list(CAMERA_NAMES)}")
        if name in sensor_names:
            out[name] = Camera(
                image=read_jpeg(sensor_blobs_path / cam["data_path"]),
                sensor2lidar_rotation=np.asarray(cam["sensor2lidar_rotation"]),
                sensor2lidar_translation=np.asarray(cam["sensor2lidar_translation"]),
                intrinsics=np.asarray(cam["cam_intrinsic"]),
                distortion=np.asarray(cam["distortion"]),
            )
        else:
            out[name] = Camera()
    missing = sorted(known - set(out))
    if missing:
        raise DataFormatError(f"frame {frame['token']}: cams lacks {missing}")
    return Cameras(**out)


def lidar_from_frame(frame: dict, sensor_blobs_path: Path, sensor_names: list[str]) -> Lidar:
    if "lidar_pc" not in sensor_names:
        return Lidar()
    path = sensor_blobs_path / frame["lidar_path"]
    if not path.is_file():
        raise FileNotFoundError(f"lidar file not found: {path}")
    return Lidar(read_pcd(path))


def annotations_from_frame(frame: dict) -> Annotations:
    anns = frame["anns"]
    return Annotations(
        boxes=np.asarray(anns["gt_boxes"], dtype=np.float64).reshape(-1, 7),
        names=[str(n) for n in anns["gt_names"]],
        velocity_3d=np.asarray(anns["gt_velocity_3d"], dtype=np.float64).reshape(-1, 3),
        instance_tokens=list(anns["instance_tokens"]),
        track_tokens=list(anns["track_tokens"]),
    )


def scene_from_frames(
    frames: list[dict],
    sensor_blobs_path: Path,
    num_history_frames: int,
    num_future_frames: int,
    sensor_config: SensorConfig,
    map_api=None,
    source: str = "",
) -> Scene:
    """Build a Scene (navsim ``Scene.from_scene_dict_list``); ``map_api`` is attached as given."""
    cur = frames[num_history_frames - 1]
    meta = SceneMetadata(
        log_name=cur["log_name"],
        scene_token=cur["scene_token"],
        map_name=cur["map_location"],
        initial_token=cur["token"],
        num_history_frames=num_history_frames,
        num_future_frames=num_future_frames,
    )
    built = []
    for i, fr in enumerate(frames):
        validate_frame(fr, source or cur["log_name"], strict=False)
        names = sensor_config.get_sensors_at_iteration(i)
        built.append(
            Frame(
                token=fr["token"],
                timestamp=int(fr["timestamp"]),
                roadblock_ids=[str(r) for r in fr["roadblock_ids"]],
                traffic_lights=[(int(c), bool(r)) for c, r in fr["traffic_lights"]],
                annotations=annotations_from_frame(fr),
                ego_status=ego_status_from_frame(fr),
                lidar=lidar_from_frame(fr, sensor_blobs_path, names),
                cameras=cameras_from_frame(fr, sensor_blobs_path, names),
            )
        )
    return Scene(scene_metadata=meta, map_api=map_api, frames=built)


def agent_input_from_frames(
    frames: list[dict], sensor_blobs_path: Path, num_history_frames: int, sensor_config: SensorConfig
) -> AgentInput:
    """AgentInput of the first ``num_history_frames`` frames (no annotations, no map)."""
    hist = frames[:num_history_frames]
    for fr in hist:
        missing = [k for k in REQUIRED_FRAME_KEYS if k != "anns" and k not in fr]
        if missing:
            raise DataFormatError(f"frame {fr.get('token', '?')}: lacks keys {missing}")
    statuses = relative_ego_statuses([ego_status_from_frame(f) for f in hist])
    cams, lidars = [], []
    for i, fr in enumerate(hist):
        names = sensor_config.get_sensors_at_iteration(i)
        cams.append(cameras_from_frame(fr, sensor_blobs_path, names))
        lidars.append(lidar_from_frame(fr, sensor_blobs_path, names))
    return AgentInput(ego_statuses=statuses, cameras=cams, lidars=lidars)


class SceneLoader:
    """Scenes of one data split selected by a SceneFilter (navsim ``SceneLoader``).

    Args:
        navsim_log_path: ``<data_root>/navsim_logs/<split>``. sensor_blobs_path: ``<data_root>/sensor_blobs/<split>``.
        scene_filter: which scenes. sensor_config: which sensors ``get_scene_from_token`` and
            ``get_agent_input_from_token`` read (default none). maps_root: folder with ``nuplan-maps-v1.0.json``;
            when None, Scenes carry no map.
    """

    def __init__(
        self,
        navsim_log_path: str | Path,
        sensor_blobs_path: str | Path,
        scene_filter: SceneFilter,
        sensor_config: SensorConfig | None = None,
        maps_root: str | Path | None = None,
    ) -> None:
        self.navsim_log_path = Path(navsim_log_path)
        self.sensor_blobs_path = Path(sensor_blobs_path)
        self.scene_filter = scene_filter
        self.sensor_config = sensor_config or SensorConfig.build_no_sensors()
        self.maps_root = None if maps_root is None else Path(maps_root)
        self._frames, self._sources = filter_scenes(self.navsim_log_path, scene_filter)

    @property
    def tokens(self) -> list[str]:
        return list(self._frames)

    def __len__(self) -> int:
        return len(self._frames)

    def __getitem__(self, idx: int) -> str:
        return self.tokens[idx]

    def _window(self, token: str) -> list[dict]:
        try:
            return self._frames[token]
        except KeyError:
            raise SceneNotFoundError(f"scene token {token} is not in this loader ({self.navsim_log_path})") from None

    def source_of(self, token: str) -> Path:
        self._window(token)
        return self._sources[token]

    def get_scene_metadata(self, token: str) -> SceneMetadata:
        """Metadata only: no sensors, no map, no annotation arrays."""
        w = self._window(token)
        cur = w[self.scene_filter.num_history_frames - 1]
        return SceneMetadata(
            cur["log_name"],
            cur["scene_token"],
            cur["map_location"],
            cur["token"],
            self.scene_filter.num_history_frames,
            self.scene_filter.num_future_frames,
        )

    def get_scene_from_token(self, token: str) -> Scene:
        w = self._window(token)
        map_api = None
        if self.maps_root is not None:
            from prodrive.maps.api import load_map_api

            map_api = load_map_api(self.maps_root, w[self.scene_filter.num_history_frames - 1]["map_location"])
        return scene_from_frames(
            w,
            self.sensor_blobs_path,
            self.scene_filter.num_history_frames,
            self.scene_filter.num_future_frames,
            self.sensor_config,
            map_api,
            str(self._sources[token]),
        )

    def get_agent_input_from_token(self, token: str) -> AgentInput:
        return agent_input_from_frames(
            self._window(token), self.sensor_blobs_path, self.scene_filter.num_history_frames, self.sensor_config
        )

    def subset(self, tokens: list[str], sensor_config: SensorConfig | None = None) -> "SceneLoader":
        """A loader of ``tokens`` only, sharing this one's frame windows (nothing is read again), optionally with
        other sensors: what a per-log worker needs, small enough to send to a process."""
        out = copy.copy(self)
        out._frames = {t: self._window(t) for t in tokens}
        out._sources = {t: self._sources[t] for t in tokens}
        if sensor_config is not None:
            out.sensor_config = sensor_config
        return out

    def get_tokens_list_per_log(self) -> dict[str, list[str]]:
        out: dict[str, list[str]] = {}
        for token, w in self._frames.items():
            out.setdefault(w[0]["log_name"], []).append(token)
        return out
