"""ProDrive's modules: shapes, gradient paths, ablation switches, the coupling's geometry."""

import math

import pytest
import torch

from prodrive.errors import ConfigError
from prodrive.models.ego_attention import box_reference_points, project_to_cameras
from prodrive.models.prodrive import ProDrive
from prodrive.models.prodrive_config import prodrive_config
from prodrive.models.world_model import final_score, splat


def features(cfg, b=2, seed=0):
    g = torch.Generator().manual_seed(seed)
    c = len(cfg.ego_cameras)
    f = {
        "ego_images": torch.rand(b, c, 3, *cfg.ego_image_hw, generator=g),
        "lidar2img": forward_camera(cfg.ego_image_hw)[None, None].expand(b, c, 4, 4).clone(),
        "ego_status": torch.randn(b, 11, generator=g),
        "env_status": torch.randn(b, 8, generator=g),
        "env_image": torch.rand(b, 3, *cfg.env_image_hw, generator=g),
        "lidar": torch.rand(b, 1, cfg.lidar_pixels, cfg.lidar_pixels, generator=g),
    }
    return f


def forward_camera(hw, f=None, cam_xyz=(1.0, 0.0, 1.5)):
    """lidar2img of a pinhole camera at ``cam_xyz`` looking along +x (ego frame)."""
    h, w = hw
    f = f or w / 2
    k = torch.tensor([[f, 0, w / 2, 0], [0, f, h / 2, 0], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=torch.float32)
    rot = torch.tensor([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]])  # camera (x right, y down, z fwd) -> ego
    e2c = torch.eye(4)
    e2c[:3, :3] = rot.T
    e2c[:3, 3] = -rot.T @ torch.tensor(cam_xyz)
    return k @ e2c


def test_every_output_has_its_documented_shape():
    cfg = prodrive_config("ci")
    out = ProDrive(cfg)(features(cfg))
    b, k, t, d = 2, cfg.num_proposals, cfg.num_poses, cfg.d_model
    assert len(out.ego.proposals) == cfg.num_stages and out.ego.trajectories.shape == (b, k, t, 3)
    assert out.ego.tokens.shape == (b, k, t, d) and out.ego.score_logits.shape == (b, k, 6)
    assert out.ego.key_agents.shape == (b, k, 40, 2, 9) and out.ego.ego_area.shape == (b, k, 40, 2)
    assert out.ego.bev.shape == (b, 7, *cfg.bev_map_hw)
    assert out.ego.det_states.shape == (b, cfg.num_detections, 5) and out.ego.det_logits.shape == (
        b,
        cfg.num_detections,
    )
    assert out.reward.imitation_logits.shape == (b, k) and out.reward.sim_logits.shape == (b, k, 5)
    assert out.reward.score.shape == (b, k) and out.bev_current.shape == out.bev_future.shape == (b, 8, *cfg.bev_map_hw)
    assert out.trajectory.shape == (b, t, 3) and out.selected.shape == (b,)
    assert torch.equal(out.selected, out.reward.score.argmax(-1))


def _env_loss(out):
    return out.reward.sim_logits.sum() + out.reward.imitation_logits.sum() + out.bev_future.mean()


@pytest.mark.parametrize("pg", [True, False])
def test_world_model_losses_reach_the_planner_only_with_the_proactive_gradient(pg):
    cfg = prodrive_config("ci", proactive_gradient=pg)
    model = ProDrive(cfg)
    _env_loss(model(features(cfg))).backward()
    planner = [model.ego.traj[-1].weight, model.ego.queries.weight, model.ego.refiner.ffn[0].weight]
    reached = [p.grad is not None and p.grad.abs().sum() > 0 for p in planner]
    assert all(reached) if pg else not any(reached)
    assert model.wm.transformer.layers[0].linear1.weight.grad.abs().sum() > 0  # the Env Module always learns


def test_ego_tokens_are_injected_at_t_i_only():
    cfg = prodrive_config("ci", wm_iterations=4)
    assert cfg.state_steps == [1, 3, 5, 7] and prodrive_config("ci").state_steps == [3, 7]
    model = ProDrive(cfg)
    b, k, t, d = 1, cfg.num_proposals, cfg.num_poses, cfg.d_model
    q = torch.randn(b, k, t, d, requires_grad=True)
    bev = torch.randn(b, 16, d)
    r = model.wm(bev, torch.randn(b, k, d), q, torch.zeros(b, k, t, 3), cfg.reward_weights)
    r.sim_logits.sum().backward()
    touched = q.grad.abs().sum((0, 1, 3)) > 0
    assert touched.tolist() == [i in cfg.state_steps for i in range(t)]


def test_ablation_switches_change_the_architecture():
    wo_wm = ProDrive(prodrive_config("ci", world_model=False))
    assert not hasattr(wo_wm, "backbone") and hasattr(wo_wm, "reward_mlp")
    out = wo_wm(features(wo_wm.cfg))
    assert out.bev_current is None and out.reward.sim_logits.shape == (2, 8, 5)
    wo_et = ProDrive(prodrive_config("ci", ego_token_injection=False))
    assert wo_et.wm.extra == 1 and wo_et.wm.state_mlp is None and wo_et.wm.scene_pos.num_embeddings == 16 + 1
    full = ProDrive(prodrive_config("ci"))
    assert full.wm.extra == 2 and full.wm.scene_pos.num_embeddings == 16 + 2
    mha = ProDrive(prodrive_config("ci", self_attention="mha"))
    assert mha(features(mha.cfg)).ego.trajectories.shape == (2, 8, 8, 3)
    with pytest.raises(ConfigError, match="divisible"):
        prodrive_config("ci", wm_iterations=3)
    with pytest.raises(ConfigError, match="unknown"):
        prodrive_config("ci", num_proposal=3)


def test_splat_adds_the_token_bilinearly_on_wote_grid():
    bev = torch.zeros(1, 1, 64, 2)
    tok = torch.ones(1, 1, 2)
    at_origin = splat(bev, tok, torch.zeros(1, 1, 2), (8, 8))[0, 0, :, 0]
    assert at_origin[4] == 1.0 and at_origin.sum() == 1.0  # row 0, column w/2
    half_row = splat(bev, tok, torch.tensor([[[2.0, 0.0]]]), (8, 8))[0, 0, :, 0]  # 4 m per row
    assert half_row[4] == pytest.approx(0.5) and half_row[12] == pytest.approx(0.5)
    outside = splat(bev, tok, torch.tensor([[[-10.0, 0.0]]]), (8, 8))
    assert outside.abs().sum() == 0


def test_final_score_is_the_weighted_log_formula():
    im = torch.tensor([[0.0, 1.0]])
    sim = torch.tensor([[[0.0, 1.0, 2.0, -1.0, 0.5], [1.0, 1.0, 1.0, 1.0, 1.0]]])
    w = (0.1, 0.5, 0.5, 1.0)
    p = torch.sigmoid(sim)
    r_im = torch.softmax(im, -1)
    ref = (
        w[0] * torch.log(r_im)
        + w[1] * torch.log(p[..., 0])
        + w[2] * torch.log(p[..., 1])
        + w[3] * torch.log(5 * p[..., 3] + 2 * p[..., 4] + 5 * p[..., 2])
    )
    assert torch.allclose(final_score(im, sim, w), ref, atol=1e-6)


def test_waypoint_boxes_project_into_the_camera_that_sees_them():
    wp = torch.tensor([[[[10.0, 0.0, 0.0]], [[-10.0, 0.0, 0.0]]]])  # (B=1, K=2, T=1, 3): ahead and behind
    pts = box_reference_points(wp, (0.0, 2.0), (0.25, 0.1))
    assert pts.shape == (1, 2, 8, 3)
    centre = pts[0, 0, :, :2].mean(0)
    assert torch.allclose(centre, torch.tensor([10.0 + 1.461, 0.0]), atol=1e-5)
    uv, valid = project_to_cameras(pts, forward_camera((32, 64))[None, None], (32, 64))
    assert valid[0, 0, 0].all() and not valid[0, 0, 1].any()
    # the box centre line projects to the horizontal image centre
    assert torch.allclose(uv[0, 0, 0, :, 0].mean(), torch.tensor(0.5), atol=1e-5)


def test_paper_preset_has_the_paper_sizes_and_runs_one_sample():
    cfg = prodrive_config("paper")
    assert (cfg.num_proposals, cfg.num_poses, cfg.d_model, cfg.num_stages, len(cfg.ego_cameras)) == (64, 8, 256, 4, 4)
    assert cfg.ego_backbone_layers == cfg.env_backbone_layers == (3, 4, 6, 3)  # ResNet-34s
    model = ProDrive(cfg).eval()
    n = sum(p.numel() for p in model.parameters())
    assert 60e6 < n < 130e6, n
    with torch.no_grad():
        out = model(features(cfg, b=1))
    assert out.ego.trajectories.shape == (1, 64, 8, 3) and torch.isfinite(out.reward.score).all()
    assert not math.isnan(float(out.trajectory.sum()))


def test_kinematic_decoding_gives_proposals_within_the_comfort_bounds_by_construction():
    from prodrive.models.ego_module import KIN_ACCEL, KIN_YAW_RATE, kinematic_poses

    raw = torch.randn(3, 16, 8, 3, dtype=torch.float64) * 5.0
    speed = torch.tensor([0.0, 6.0, 14.0], dtype=torch.float64)
    poses = kinematic_poses(raw, speed)  # (3, 16, 8, 3)
    heading = torch.cat([torch.zeros(3, 16, 1, dtype=torch.float64), poses[..., 2]], -1)
    assert (heading.diff(dim=-1).abs() <= KIN_YAW_RATE * 0.5 + 1e-12).all()
    xy = torch.cat([torch.zeros(3, 16, 1, 2, dtype=torch.float64), poses[..., :2]], -2)
    step = xy.diff(dim=-2).norm(dim=-1) / 0.5  # mean speed of each 0.5 s step
    v_prev = torch.cat([speed[:, None, None].expand(3, 16, 1), step[..., :-1]], -1)
    assert (step >= 0).all() and ((step - v_prev) / 0.5 <= KIN_ACCEL[1] + 1e-9).all()  # never faster than 2.4 m/s^2
    cfg = prodrive_config("ci", trajectory_decoding="kinematic")
    out = ProDrive(cfg)(features(cfg))
    assert out.ego.trajectories.shape == (2, cfg.num_proposals, cfg.num_poses, 3)
    out.ego.trajectories.sum().backward()  # differentiable end to end
    with pytest.raises(ConfigError, match="trajectory_decoding"):
        prodrive_config("ci", trajectory_decoding="splines")
