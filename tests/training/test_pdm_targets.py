"""Online per-proposal PDM targets agree with the scorer and locate the key agents."""

import numpy as np
import torch

from prodrive.scoring import SceneBatch, score_proposals
from prodrive.training.pdm_targets import online_targets

from ..scoring.conftest import box, micro_scene, straight


def test_online_targets_are_the_scorers_and_name_the_colliding_agent():
    lead = ("lead", "vehicle", True, [2.0, 0.0], lambda t: box(20.0 + 0.2 * t, 0.0))
    scene = micro_scene([lead])
    props = torch.tensor(np.stack([straight(8.0), straight(2.0), straight(8.0, 3.5)]), dtype=torch.float32)[None]
    tg = online_targets(props, [scene])
    ref = score_proposals(props.double(), SceneBatch.collate([scene]))
    assert torch.allclose(tg["pdms"], ref.score.float())
    assert torch.allclose(tg["subscores"][..., 0], ref.no_at_fault_collisions.float())
    assert tg["area"].shape == (1, 3, 40, 2) and tg["key_corners"].shape == (1, 3, 40, 2, 4, 2)
    crash = int(ref.collision_time_idx[0, 0])
    assert ref.no_at_fault_collisions[0, 0] == 0 and crash > 0
    v = tg["key_valid"][0, 0, :, 0]
    assert v[:crash].all() and not v[crash:].any()  # steps 1..crash (index 0 = 0.1 s)
    # the lead's corners, in the ego frame (ego at the origin heading +x here), at step 1 (0.1 s)
    assert torch.allclose(tg["key_corners"][0, 0, 0, 0], torch.tensor(box(20.2, 0.0), dtype=torch.float32), atol=1e-5)
    assert not tg["key_valid"][0, 1].any()  # the slow proposal never collides
