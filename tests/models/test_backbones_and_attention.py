import pytest
import torch
import torch.nn.functional as F

from prodrive.models.backbones import ResNet, ResNetConfig, load_local_weights, resnet34
from prodrive.models.deformable import MSDeformAttn, ms_deform_attn, ms_deform_attn_reference


def test_resnet34_has_torchvision_names_and_size():
    m = resnet34(num_classes=1000)
    keys = set(m.state_dict())
    for k in (
        "conv1.weight",
        "bn1.running_mean",
        "layer1.0.conv1.weight",
        "layer2.0.downsample.0.weight",
        "layer2.0.downsample.1.running_var",
        "layer4.2.bn2.weight",
        "fc.weight",
        "fc.bias",
    ):
        assert k in keys, k
    assert sum(p.numel() for p in m.parameters()) == 21_797_672  # torchvision resnet34


def test_feature_strides_and_lidar_input():
    m = ResNet(ResNetConfig(layers=(1, 1, 1, 1), widths=(8, 16, 24, 32), in_channels=1, stem_width=8))
    feats = m.forward_features(torch.zeros(2, 1, 64, 64))
    assert [f.shape[1:] for f in feats] == [(8, 32, 32), (8, 16, 16), (16, 8, 8), (24, 4, 4), (32, 2, 2)]


def test_local_weights_load_and_missing_files_fail(tmp_path):
    src = resnet34(num_classes=1000)
    torch.save(src.state_dict(), tmp_path / "w.pth")
    dst = resnet34(in_channels=1)
    missing = load_local_weights(dst, tmp_path / "w.pth")
    assert missing == []
    assert torch.allclose(dst.layer3[1].conv2.weight, src.layer3[1].conv2.weight)
    with pytest.raises(FileNotFoundError, match="never downloads"):
        load_local_weights(dst, tmp_path / "nope.pth")


def test_deformable_attention_matches_the_naive_reference():
    g = torch.Generator().manual_seed(0)
    shapes = [(6, 10), (3, 5)]
    b, q, hd, dh, p = 2, 7, 2, 4, 3
    value = torch.randn(b, sum(h * w for h, w in shapes), hd, dh, generator=g, dtype=torch.float64)
    loc = torch.rand(b, q, hd, len(shapes), p, 2, generator=g, dtype=torch.float64) * 1.2 - 0.1  # some outside
    wts = torch.rand(b, q, hd, len(shapes), p, generator=g, dtype=torch.float64)
    fast = ms_deform_attn(value, shapes, loc, wts)
    ref = ms_deform_attn_reference(value, shapes, loc, wts)
    assert fast.shape == (b, q, hd * dh)
    torch.testing.assert_close(fast, ref, atol=1e-10, rtol=1e-10)


def test_deformable_module_gradients_reach_queries_and_values():
    m = MSDeformAttn(dim=16, num_heads=2, num_levels=2, num_points=2)
    torch.nn.init.normal_(m.sampling_offsets.weight, std=0.1)  # the DETR init makes offsets query-independent
    torch.nn.init.normal_(m.attention_weights.weight, std=0.1)
    shapes = [(4, 4), (2, 2)]
    query = torch.randn(1, 5, 16, requires_grad=True)
    value = torch.randn(1, 20, 16, requires_grad=True)
    ref = torch.rand(1, 5, 2, 2)
    out = m(query, ref, value, shapes)
    (out**2).sum().backward()
    assert out.shape == (1, 5, 16) and query.grad.abs().sum() > 0 and value.grad.abs().sum() > 0


def test_privileged_raster_puts_each_bev_class_where_the_lidar_raster_has_that_place():
    from prodrive.models.transfuser_model import privileged_raster

    bev = torch.zeros(1, 32, 64, dtype=torch.long)  # x in [0, 32) m at 1 m, y in [-32, 32) m at 1 m
    bev[0, 10, 32] = 5  # a vehicle cell at x = 10 m, y = 0 m
    bev[0, 0:4, 0:2] = 1  # road at x in [0, 4) m, y in [-32, -30) m
    r = privileged_raster(bev, 64)  # (1, 6, 64, 64): rows x in [-32, 32) m, columns y in [-32, 32) m
    assert r.shape == (1, 6, 64, 64) and r[:, :, :32].sum() == 0
    assert r[0, 4, 32 + 10, 32] == 1 and r[0, 4].sum() == 1
    assert r[0, 0, 32:36, 0:2].sum() == 8 and r[0, 0].sum() == 8


def test_images_get_imagenet_normalisation_only_with_local_pretrained_weights(tmp_path):
    from prodrive.models.ego_module import IMAGENET_MEAN, IMAGENET_STD, ImageEncoder
    from prodrive.models.prodrive_config import prodrive_config

    cfg = prodrive_config("ci", grid_mask_prob=0.0)
    scratch = ImageEncoder(cfg).eval()
    path = tmp_path / "resnet.pth"
    torch.save(scratch.backbone.state_dict(), path)
    pretrained = ImageEncoder(prodrive_config("ci", grid_mask_prob=0.0, image_backbone_weights=str(path))).eval()
    pretrained.load_state_dict(scratch.state_dict())  # same weights: only the input normalisation differs
    assert not scratch.normalise and pretrained.normalise
    images = torch.rand(1, len(cfg.ego_cameras), 3, *cfg.ego_image_hw)
    mean, std = torch.tensor(IMAGENET_MEAN).view(1, 1, 3, 1, 1), torch.tensor(IMAGENET_STD).view(1, 1, 3, 1, 1)
    with torch.no_grad():
        assert torch.allclose(pretrained(images)[0], scratch((images - mean) / std)[0], atol=1e-5)


def test_transfuser_stride_16_tokens_double_the_bev_grid_and_keep_stride_32_weights_unchanged():
    from prodrive.errors import ConfigError
    from prodrive.models.prodrive import pool_to
    from prodrive.models.transfuser_model import TransfuserModel, transfuser_config

    coarse, fine = transfuser_config("ci"), transfuser_config("ci", bev_stride=16)
    assert fine.bev_hw == (2 * coarse.bev_hw[0], 2 * coarse.bev_hw[1]) and fine.bev_stride == 16
    # stride 32 has navsim's parameters only (checkpoints of older runs load); stride 16 adds the lateral projection
    assert not any("bev_lateral" in k for k in TransfuserModel(coarse).state_dict())
    torch.manual_seed(0)
    model = TransfuserModel(fine).eval()
    p = fine.backbone.lidar_pixels
    feats = {
        "env_image": torch.zeros(1, 3, *fine.backbone.image_hw),
        "lidar": torch.zeros(1, 1, p, p),
        "env_status": torch.zeros(1, 8),
    }
    feats["lidar"][0, 0, p - 4 :, :4] = 1.0  # returns in one corner: x far ahead, y = -32 m
    tokens = {}
    model.bev_decoder.register_forward_pre_hook(lambda m, args: tokens.__setitem__("bev", args[0]))
    with torch.no_grad():
        model(feats)
        with_lateral = tokens["bev"].clone()
        model.bev_lateral.weight.zero_()
        model.bev_lateral.bias.zero_()
        model(feats)
    h, w = fine.bev_hw
    assert with_lateral.shape == (1, h * w, fine.d_model)
    # without the lateral stage-3 path the fine grid is the stride-32 projection upsampled: no finer detail
    stages, _ = model.backbone.forward_stages(feats["env_image"], feats["lidar"])
    up = pool_to(
        F.interpolate(model.bev_proj(stages[-1]), size=stages[-2].shape[-2:], mode="bilinear", align_corners=False),
        (h, w),
    )
    assert torch.allclose(tokens["bev"], up.flatten(2).transpose(1, 2), atol=1e-5)
    assert not torch.allclose(with_lateral, tokens["bev"], atol=1e-3)
    with pytest.raises(ConfigError, match="bev_stride"):
        transfuser_config("ci", bev_stride=8)
