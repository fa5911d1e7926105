"""The submission pickle has navsim v1.1's structure and class paths, and reads back without prodrive's classes."""

import io
import pickle

import numpy as np

from prodrive.cli.main import main


class _NavsimStandIn:
    """What navsim's unpickler would build: an object with the pickled attributes (the path is recorded)."""


def _load_as_navsim(data: bytes):
    seen = set()

    class Unpickler(pickle.Unpickler):
        def find_class(self, module, name):
            if module.startswith(("navsim", "nuplan")):
                seen.add(f"{module}.{name}")
                return type(name, (_NavsimStandIn,), {})
            if module.startswith("prodrive"):
                raise AssertionError(f"the pickle needs prodrive: {module}.{name}")
            return super().find_class(module, name)

    return Unpickler(io.BytesIO(data)).load(), seen


def test_submission_round_trips_with_navsim_class_paths_and_every_token(ci_world, tmp_path, capsys):
    out = tmp_path / "submission.pkl"
    assert (
        main(
            [
                "submission",
                "--data",
                str(ci_world),
                "--split",
                "synthetic_test",
                "--agent",
                "constant_velocity",
                "--out",
                str(out),
                "--team",
                "t",
                "--authors",
                "A, B",
                "--email",
                "a@b.c",
                "--institution",
                "I",
                "--country",
                "C",
            ]
        )
        == 0
    )
    sub, seen = _load_as_navsim(out.read_bytes())
    assert set(sub) == {"team_name", "authors", "email", "institution", "country / region", "predictions"}
    assert sub["authors"] == ["A", "B"] and sub["country / region"] == "C"
    assert seen == {
        "navsim.common.dataclasses.Trajectory",
        "nuplan.planning.simulation.trajectory.trajectory_sampling.TrajectorySampling",
    }
    assert isinstance(sub["predictions"], list) and len(sub["predictions"]) == 1
    preds = sub["predictions"][0]
    from prodrive.data.loader import SceneLoader
    from prodrive.data.paths import data_paths
    from prodrive.data.scene_filter import load_scene_filter

    paths, yaml_path = data_paths(ci_world, "synthetic_test")
    tokens = SceneLoader(paths.navsim_logs, paths.sensor_blobs, load_scene_filter(yaml_path)).tokens
    assert sorted(preds) == sorted(tokens)
    traj = next(iter(preds.values()))
    assert traj.poses.dtype == np.float32 and traj.poses.shape == (8, 3) and np.isfinite(traj.poses).all()
    s = traj.trajectory_sampling
    assert (s.num_poses, s.time_horizon, s.interval_length) == (8, 4.0, 0.5)
