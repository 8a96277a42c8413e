"""The encoders: e2D (heatmap CNN or ResNet-50) and e3D (residual 3D blocks).

Shapes: N images (= B x V views), C channels, H W input, h w feature map,
D voxels per side. All modules are plain ``torch.nn.Module`` with plain
arguments.
"""

from __future__ import annotations

import torch
from torch import nn

from mvcap.errors import MvcapInputError


# --------------------------------------------------------------------------- 2D


class ResBlock2D(nn.Module):
    """Basic residual block: 3x3 conv-BN-ReLU, 3x3 conv-BN, plus a (strided 1x1) shortcut."""

    def __init__(self, in_channels: int, out_channels: int, stride: int = 1):
        super().__init__()
        self.conv1 = nn.Conv2d(in_channels, out_channels, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(out_channels)
        self.conv2 = nn.Conv2d(out_channels, out_channels, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(out_channels)
        self.relu = nn.ReLU(inplace=True)
        self.shortcut: nn.Module = nn.Identity()
        if stride != 1 or in_channels != out_channels:
            self.shortcut = nn.Sequential(
                nn.Conv2d(in_channels, out_channels, 1, stride, bias=False), nn.BatchNorm2d(out_channels)
            )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.relu(self.bn1(self.conv1(x)))
        y = self.bn2(self.conv2(y))
        return self.relu(y + self.shortcut(x))


class HeatmapEncoder(nn.Module):
    """e2D for keypoint heatmaps.

    A stride-2 3x3 stem to ``widths[0]`` channels, then one residual block per
    later width, each halving the resolution. Input (N, J + P, S, S): J heatmaps in
    [0, 1], then P constant planes (the source's joint mask and identity), which enter
    as a learned per-channel offset after the stem's batch norm (a constant input
    through the convolution would only be cancelled by the norm in training and drift
    in its running mean); output (N, widths[-1], S / 2**len(widths), same) features.
    """

    def __init__(self, in_channels: int, widths: tuple[int, ...] = (16, 32), plane_channels: int = 0):
        super().__init__()
        if not widths:
            raise MvcapInputError("HeatmapEncoder: widths is empty")
        self.heatmap_channels = int(in_channels) - int(plane_channels)
        self.stem = nn.Sequential(
            nn.Conv2d(self.heatmap_channels, widths[0], 3, 2, 1, bias=False),
            nn.BatchNorm2d(widths[0]),
            nn.ReLU(inplace=True),
        )
        self.planes: nn.Linear | None = None
        if plane_channels:
            self.planes = nn.Linear(int(plane_channels), widths[0], bias=False)
            nn.init.zeros_(self.planes.weight)
        self.stages = nn.Sequential(*[ResBlock2D(a, b, 2) for a, b in zip(widths[:-1], widths[1:])])
        self.out_channels = widths[-1]
        self.stride = 2 ** len(widths)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        J = self.heatmap_channels
        h = self.stem[1](self.stem[0](x[:, :J]))
        if self.planes is not None:
            h = h + self.planes(x[:, J:, 0, 0])[:, :, None, None]
        return self.stages(self.stem[2](h))


class Bottleneck(nn.Module):
    """ResNet v1.5 bottleneck (stride on the 3x3 conv), torchvision's layer names."""

    expansion = 4

    def __init__(self, in_channels: int, width: int, stride: int = 1):
        super().__init__()
        out = width * self.expansion
        self.conv1 = nn.Conv2d(in_channels, width, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(width)
        self.conv2 = nn.Conv2d(width, width, 3, stride, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(width)
        self.conv3 = nn.Conv2d(width, out, 1, bias=False)
        self.bn3 = nn.BatchNorm2d(out)
        self.relu = nn.ReLU(inplace=True)
        self.downsample: nn.Module | None = None
        if stride != 1 or in_channels != out:
            self.downsample = nn.Sequential(nn.Conv2d(in_channels, out, 1, stride, bias=False), nn.BatchNorm2d(out))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        idt = x if self.downsample is None else self.downsample(x)
        y = self.relu(self.bn1(self.conv1(x)))
        y = self.relu(self.bn2(self.conv2(y)))
        y = self.bn3(self.conv3(y))
        return self.relu(y + idt)


class ResNet50(nn.Module):
    """ResNet-50 without the classifier: (N, 3, H, W) -> (N, 2048, H/32, W/32).

    Input: RGB in [0, 1]; ImageNet mean/std normalisation is applied inside.
    Parameter names match torchvision's ``resnet50`` (conv1, bn1, layer1..4), so
    its state dict loads with ``load_state_dict(sd, strict=False)`` (the ``fc``
    keys are unused). No weights are shipped.
    """

    def __init__(self):
        super().__init__()
        self.conv1 = nn.Conv2d(3, 64, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        layers, cin = [], 64
        for width, blocks, stride in ((64, 3, 1), (128, 4, 2), (256, 6, 2), (512, 3, 2)):
            mods = []
            for b in range(blocks):
                mods.append(Bottleneck(cin, width, stride if b == 0 else 1))
                cin = width * Bottleneck.expansion
            layers.append(nn.Sequential(*mods))
        self.layer1, self.layer2, self.layer3, self.layer4 = layers
        self.register_buffer("mean", torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1), persistent=False)
        self.out_channels = 2048
        self.stride = 32
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
        for m in self.modules():
            if isinstance(m, Bottleneck):
                nn.init.zeros_(m.bn3.weight)  # each block starts as the identity

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = (x - self.mean) / self.std
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        return self.layer4(self.layer3(self.layer2(self.layer1(x))))


# --------------------------------------------------------------------------- 3D


class Res3DBlock(nn.Module):
    """3D residual block: 3x3x3 conv-BN-ReLU, 3x3x3 conv-BN, plus a 1x1x1 shortcut when widths differ."""

    def __init__(self, in_channels: int, out_channels: int):
        super().__init__()
        self.conv1 = nn.Conv3d(in_channels, out_channels, 3, 1, 1, bias=False)
        self.bn1 = nn.BatchNorm3d(out_channels)
        self.conv2 = nn.Conv3d(out_channels, out_channels, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm3d(out_channels)
        self.relu = nn.ReLU(inplace=True)
        self.shortcut: nn.Module = nn.Identity()
        if in_channels != out_channels:
            self.shortcut = nn.Sequential(
                nn.Conv3d(in_channels, out_channels, 1, bias=False), nn.BatchNorm3d(out_channels)
            )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.relu(self.bn1(self.conv1(x)))
        y = self.bn2(self.conv2(y))
        return self.relu(y + self.shortcut(x))


class Encoder3D(nn.Module):
    """e3D: one residual block per width, max-pooling by 2 after each until the volume is 2x2x2.

    Input (B, C, D, D, D); output (B, widths[-1], 2, 2, 2). ``widths`` needs at
    least log2(D) - 1 entries (3 for D = 16); extra stages run at 2x2x2.
    """

    def __init__(self, in_channels: int, volume_size: int = 16, widths: tuple[int, ...] = (16, 32, 64, 128)):
        super().__init__()
        d = int(volume_size)
        if d < 4 or d & (d - 1):
            raise MvcapInputError(f"Encoder3D: volume_size {d} (expected a power of two >= 4)")
        pools = d.bit_length() - 2
        if len(widths) < pools:
            raise MvcapInputError(f"Encoder3D: {len(widths)} widths for volume_size {d} (expected at least {pools})")
        mods: list[nn.Module] = []
        cin = in_channels
        for i, w in enumerate(widths):
            mods.append(Res3DBlock(cin, w))
            if i < pools:
                mods.append(nn.MaxPool3d(2))
            cin = w
        self.body = nn.Sequential(*mods)
        self.out_channels = cin
        self.volume_size = d

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.shape[0] == 1 and not self.training and x.device.type == "cpu":
            # PyTorch's CPU heuristic sends batch-1 3D convolutions to slow_conv3d (4x slower
            # than oneDNN here); a batch of two identical volumes takes the fast path.
            return self.body(torch.cat([x, x]))[:1]
        return self.body(x)
