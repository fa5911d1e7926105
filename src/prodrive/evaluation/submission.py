"""``prodrive submission``: the navtest leaderboard pickle that navsim v1.1's ``run_create_submission_pickle.py``
writes.

The pickle holds a dict ``team_name``, ``authors``, ``email``, ``institution``, ``country / region`` and
``predictions``, a one-element list of ``{token: Trajectory}`` over every scene of the split (docs/data.md,
"Submission pickle"). The trajectories are pickled under navsim's class paths (``navsim.common.dataclasses.Trajectory``
holding nuPlan's ``TrajectorySampling``), so navsim's own code unpickles them without prodrive; the arrays are
written so that numpy 1.x reads them. Nothing of navsim is imported to write it.
"""

from __future__ import annotations

import io
import pickle
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from prodrive.agents.base import AbstractAgent
from prodrive.data.atomic import atomic_write_bytes
from prodrive.data.loader import SceneLoader
from prodrive.data.pickle_io import _Numpy1CompatiblePickler
from prodrive.datatypes.trajectory import TrajectorySampling

TRAJECTORY_CLASS = ("navsim.common.dataclasses", "Trajectory")
SAMPLING_CLASS = ("nuplan.planning.simulation.trajectory.trajectory_sampling", "TrajectorySampling")


@dataclass
class NavsimTrajectorySampling:
    """Stands for nuPlan's ``TrajectorySampling`` in the pickle (same fields)."""

    num_poses: int
    time_horizon: float
    interval_length: float


@dataclass
class NavsimTrajectory:
    """Stands for navsim's ``Trajectory`` in the pickle: poses (8, 3) float32, ego frame, and their sampling."""

    poses: np.ndarray
    trajectory_sampling: NavsimTrajectorySampling


_CLASS_PATHS = {NavsimTrajectory: TRAJECTORY_CLASS, NavsimTrajectorySampling: SAMPLING_CLASS}


class _SubmissionPickler(
    pickle._Pickler
):  # the Python pickler: its save_global can name classes that are not installed
    reducer_override = _Numpy1CompatiblePickler.reducer_override

    def save_global(self, obj, name=None):
        path = _CLASS_PATHS.get(obj)
        if path is None:
            return super().save_global(obj, name)
        self.save(path[0])
        self.save(path[1])
        self.write(pickle.STACK_GLOBAL)
        self.memoize(obj)


def submission_bytes(
    predictions: dict[str, np.ndarray],
    team_name: str,
    authors: list[str],
    email: str,
    institution: str,
    country: str,
    sampling: TrajectorySampling = TrajectorySampling(num_poses=8, interval_length=0.5),
) -> bytes:
    """The pickle of ``predictions`` (token -> (8, 3) ego-frame poses)."""
    ts = NavsimTrajectorySampling(
        int(sampling.num_poses), float(sampling.time_horizon), float(sampling.interval_length)
    )
    output = {tok: NavsimTrajectory(np.asarray(p, dtype=np.float32), ts) for tok, p in predictions.items()}
    submission = {
        "team_name": team_name,
        "authors": list(authors),
        "email": email,
        "institution": institution,
        "country / region": country,
        "predictions": [output],
    }
    buf = io.BytesIO()
    _SubmissionPickler(buf, protocol=4).dump(submission)
    return buf.getvalue()


def create_submission(
    agent: AbstractAgent,
    loader: SceneLoader,
    out: str | Path,
    team_name: str,
    authors: list[str],
    email: str,
    institution: str,
    country: str,
    progress: bool = True,
) -> dict:
    """Drive ``agent`` on every scene of ``loader`` and write the submission pickle to ``out`` (atomically).

    Raises:
        ValueError: a trajectory is not 8 x 3 and finite (names the token); nothing is written then.
    """
    agent.initialize()
    predictions: dict[str, np.ndarray] = {}
    for tok in tqdm(loader.tokens, desc=f"submission {agent.name()}", unit="scene", disable=not progress):
        scene = loader.get_scene_from_token(tok) if agent.requires_scene else None
        poses = np.asarray(
            agent.compute_trajectory(loader.get_agent_input_from_token(tok), scene).poses, dtype=np.float64
        )
        if poses.shape != (8, 3) or not np.isfinite(poses).all():
            raise ValueError(f"scene {tok}: the agent's trajectory must be 8 x 3 and finite, got shape {poses.shape}")
        predictions[tok] = poses
    atomic_write_bytes(out, submission_bytes(predictions, team_name, authors, email, institution, country))
    return {"scenes": len(predictions), "out": str(out)}
