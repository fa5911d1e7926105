"""Frozen NAVSIM v1.1 datatypes: trajectories, ego status, sensors, annotations, frames and scenes."""

from prodrive.datatypes.annotations import Annotations as Annotations
from prodrive.datatypes.ego import EgoStatus as EgoStatus
from prodrive.datatypes.enums import CAMERA_NAMES as CAMERA_NAMES
from prodrive.datatypes.enums import NUPLAN_CATEGORIES as NUPLAN_CATEGORIES
from prodrive.datatypes.enums import BoxIndex as BoxIndex
from prodrive.datatypes.enums import LidarIndex as LidarIndex
from prodrive.datatypes.enums import PoseIndex as PoseIndex
from prodrive.datatypes.scene import AgentInput as AgentInput
from prodrive.datatypes.scene import Frame as Frame
from prodrive.datatypes.scene import Scene as Scene
from prodrive.datatypes.scene import SceneMetadata as SceneMetadata
from prodrive.datatypes.sensors import Camera as Camera
from prodrive.datatypes.sensors import Cameras as Cameras
from prodrive.datatypes.sensors import Lidar as Lidar
from prodrive.datatypes.sensors import SensorConfig as SensorConfig
from prodrive.datatypes.trajectory import Trajectory as Trajectory
from prodrive.datatypes.trajectory import TrajectorySampling as TrajectorySampling
