"""ResNet backbones with torchvision's parameter names, so torchvision/timm ResNet checkpoints load by state_dict.

Depth and width are configurable (for the small/ci presets); ``resnet34()`` is torchvision's ResNet-34 layout
(BasicBlock, [3, 4, 6, 3], widths 64-512). Random initialisation by default, as ProDrive trains from scratch; weights
only ever come from a local file (:func:`load_local_weights`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch
from torch import nn


@dataclass(frozen=True)
class ResNetConfig:
    """ResNet layout: BasicBlock counts and widths per stage, input channels, stem width."""

    layers: tuple[int, ...] = (3, 4, 6, 3)
    widths: tuple[int, ...] = (64, 128, 256, 512)
    in_channels: int = 3
    stem_width: int = 64
    num_classes: int | None = None  # add torchvision's ``fc`` head when set


class BasicBlock(nn.Module):
    """torchvision ``BasicBlock`` (3x3 - BN - ReLU - 3x3 - BN + shortcut)."""

    expansion = 1

    def __init__(self, in_ch: int, out_ch: int, stride: int = 1) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(in_ch, out_ch, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(out_ch)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = nn.Conv2d(out_ch, out_ch, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(out_ch)
        self.downsample = None
        if stride != 1 or in_ch != out_ch:
            self.downsample = nn.Sequential(nn.Conv2d(in_ch, out_ch, 1, stride, bias=False), nn.BatchNorm2d(out_ch))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.relu(out + identity)


class ResNet(nn.Module):
    """A ResNet with torchvision names (``conv1``, ``bn1``, ``layer1.0.conv1``, ``layer2.0.downsample.0`` ...).

    ``forward_features`` returns the stem output and the 4 stage outputs (timm's ``features_only``):
    strides 2 (after conv1), 4, 8, 16, 32.
    """

    def __init__(self, cfg: ResNetConfig = ResNetConfig()) -> None:
        super().__init__()
        self.cfg = cfg
        self.conv1 = nn.Conv2d(cfg.in_channels, cfg.stem_width, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(cfg.stem_width)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        in_ch = cfg.stem_width
        for i, (n, w) in enumerate(zip(cfg.layers, cfg.widths)):
            blocks = [BasicBlock(in_ch, w, 1 if i == 0 else 2)] + [BasicBlock(w, w) for _ in range(n - 1)]
            setattr(self, f"layer{i + 1}", nn.Sequential(*blocks))
            in_ch = w
        self.num_stages = len(cfg.layers)
        self.feature_channels = (cfg.stem_width,) + tuple(cfg.widths)
        if cfg.num_classes is not None:
            self.avgpool = nn.AdaptiveAvgPool2d(1)
            self.fc = nn.Linear(in_ch, cfg.num_classes)
        for m in self.modules():  # torchvision's initialisation
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)

    def stem(self, x: torch.Tensor) -> torch.Tensor:
        return self.relu(self.bn1(self.conv1(x)))

    def forward_features(self, x: torch.Tensor) -> list[torch.Tensor]:
        """(B, C, H, W) -> [stem (B, C0, H/2, W/2), stage1 (H/4), stage2 (H/8), stage3 (H/16), stage4 (H/32)]."""
        x = self.stem(x)
        feats = [x]
        x = self.maxpool(x)
        for i in range(self.num_stages):
            x = getattr(self, f"layer{i + 1}")(x)
            feats.append(x)
        return feats

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.forward_features(x)[-1]
        if self.cfg.num_classes is None:
            return x
        return self.fc(torch.flatten(self.avgpool(x), 1))


def resnet34(in_channels: int = 3, num_classes: int | None = None) -> ResNet:
    return ResNet(ResNetConfig(in_channels=in_channels, num_classes=num_classes))


def load_local_weights(model: nn.Module, path: str | Path, strict: bool = False) -> list[str]:
    """Load a torchvision/timm state_dict from a local file (never a hub); returns the missing keys.

    ``fc.*`` keys are dropped when the model has no head; a first conv with another channel count is adapted
    by summing over input channels (the usual trick for 1-channel LiDAR rasters).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"weights not found: {path} (prodrive never downloads weights)")
    sd = torch.load(path, map_location="cpu", weights_only=True)
    sd = sd.get("state_dict", sd)
    own = model.state_dict()
    sd = {k: v for k, v in sd.items() if k in own}
    w = sd.get("conv1.weight")
    if w is not None and w.shape != own["conv1.weight"].shape:
        sd["conv1.weight"] = w.sum(1, keepdim=True).expand_as(own["conv1.weight"]) / own["conv1.weight"].shape[1]
    res = model.load_state_dict(sd, strict=strict)
    return list(res.missing_keys)
