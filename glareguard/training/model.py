"""DRM-Net in PyTorch (training only) and its concat-free, batch-norm-folded inference form.

``DRMNet`` is the Table I layout of ``arch.py``: every convolution is followed by batch norm and
ReLU (the head by a sigmoid). ``fold_for_inference`` turns a trained ``DRMNet`` into
``ConcatFreeDRMNet``, the graph that is exported to ONNX: batch norm is folded into the convolutions
and each decoder's concatenation is removed, which is exact because

- a depthwise conv on ``cat(a, b)`` is the depthwise conv of each part (channels are independent), and
  the per-channel folded bias and ReLU split the same way;
- a pointwise conv on ``cat(a, b)`` is ``pw_a(a) + pw_b(b)`` (the bias added once).

ONNX Runtime then never materialises the concatenated tensors, which makes the graph faster
(docs/design.md section 6; ``glareguard bench reliability`` times it, docs/bench/reliability.json).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from glareguard.training.arch import (
    DECODER_CHANNELS,
    DOWNSAMPLE,
    ENCODER_CHANNELS,
    STEM_CHANNELS,
)


class ConvBNReLU(nn.Sequential):
    """Convolution without bias, batch norm, ReLU."""

    def __init__(self, c_in: int, c_out: int, kernel: int, stride: int = 1, groups: int = 1) -> None:
        super().__init__(
            nn.Conv2d(c_in, c_out, kernel, stride, kernel // 2, groups=groups, bias=False),
            nn.BatchNorm2d(c_out),
            nn.ReLU(inplace=True),
        )


class DWPW(nn.Module):
    """Depthwise 3x3 (stride ``stride``) then pointwise 1x1, each with batch norm and ReLU."""

    def __init__(self, c_in: int, c_out: int, stride: int) -> None:
        super().__init__()
        self.dw = ConvBNReLU(c_in, c_in, 3, stride, groups=c_in)
        self.pw = ConvBNReLU(c_in, c_out, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = self.pw(self.dw(x))
        return out


def _up2(x: torch.Tensor) -> torch.Tensor:
    return F.interpolate(x, scale_factor=2.0, mode="bilinear", align_corners=False)


class DRMNet(nn.Module):
    """Depth Reliability Map network: (B, C, H, W) normalised input -> (B, 1, H, W) reliability in [0, 1].

    ``in_channels`` is 5 (RGB, depth, |D_t - D_t-1|) or 4 (RGB-D only, the ablation). H and W must be
    multiples of 16.
    """

    def __init__(self, in_channels: int = 5) -> None:
        super().__init__()
        if in_channels not in (4, 5):
            raise ValueError(f"in_channels must be 4 or 5, got {in_channels}")
        self.in_channels = in_channels
        self.stem = ConvBNReLU(in_channels, STEM_CHANNELS, 3)
        enc: list[nn.Module] = []
        prev = STEM_CHANNELS
        for ch in ENCODER_CHANNELS:
            enc.append(DWPW(prev, ch, 2))
            prev = ch
        self.encoder = nn.ModuleList(enc)
        skips = (*reversed(ENCODER_CHANNELS[:-1]), STEM_CHANNELS)
        dec: list[nn.Module] = []
        for ch, skip in zip(DECODER_CHANNELS, skips, strict=True):
            dec.append(DWPW(prev + skip, ch, 1))
            prev = ch
        self.decoder = nn.ModuleList(dec)
        self.head = nn.Conv2d(prev, 1, 1, bias=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.dim() != 4 or x.shape[1] != self.in_channels:
            raise ValueError(f"expected (B, {self.in_channels}, H, W), got {tuple(x.shape)}")
        if x.shape[2] % DOWNSAMPLE or x.shape[3] % DOWNSAMPLE:
            raise ValueError(f"H and W must be multiples of {DOWNSAMPLE}, got {tuple(x.shape[2:])}")
        feats = [self.stem(x)]
        for block in self.encoder:
            feats.append(block(feats[-1]))
        y = feats[-1]
        for block, skip in zip(self.decoder, reversed(feats[:-1]), strict=True):
            y = block(torch.cat([_up2(y), skip], dim=1))
        return torch.sigmoid(self.head(y))


def conv_weight_count(model: nn.Module) -> int:
    """Number of convolution kernel weights (the quantity Table I counts)."""
    return sum(m.weight.numel() for m in model.modules() if isinstance(m, nn.Conv2d))


def parameter_count(model: nn.Module) -> int:
    """Every trainable parameter, biases and batch-norm affine terms included."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)


def conv_macs(model: nn.Module, height: int, width: int) -> int:
    """Multiply-accumulates of every Conv2d for one frame, measured with forward hooks."""
    total = 0

    def hook(mod: nn.Module, _inp: tuple[torch.Tensor, ...], out: torch.Tensor) -> None:
        nonlocal total
        assert isinstance(mod, nn.Conv2d)
        total += out.shape[2] * out.shape[3] * mod.weight.numel()

    handles = [m.register_forward_hook(hook) for m in model.modules() if isinstance(m, nn.Conv2d)]
    try:
        c_in = next(m for m in model.modules() if isinstance(m, nn.Conv2d)).in_channels
        was_training = model.training
        model.eval()
        with torch.no_grad():
            model(torch.zeros(1, c_in, height, width))
        model.train(was_training)
    finally:
        for h in handles:
            h.remove()
    return total


# ---------------------------------------------------------------------------------------------
# Inference form: batch norm folded, decoder concatenations removed.


def _fold(block: ConvBNReLU) -> tuple[torch.Tensor, torch.Tensor]:
    conv, bn = block[0], block[1]
    assert isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d)
    assert bn.running_var is not None and bn.running_mean is not None
    scale = bn.weight / torch.sqrt(bn.running_var + bn.eps)
    weight = conv.weight * scale.reshape(-1, 1, 1, 1)
    bias = bn.bias - bn.running_mean * scale
    return weight.detach().clone(), bias.detach().clone()


def _conv(weight: torch.Tensor, bias: torch.Tensor | None, stride: int = 1, groups: int = 1) -> nn.Conv2d:
    c_out, c_in_g, k, _ = weight.shape
    conv = nn.Conv2d(c_in_g * groups, c_out, k, stride, k // 2, groups=groups, bias=bias is not None)
    with torch.no_grad():
        conv.weight.copy_(weight)
        if bias is not None:
            assert conv.bias is not None
            conv.bias.copy_(bias)
    return conv


class _FoldedDWPW(nn.Module):
    def __init__(self, block: DWPW, stride: int) -> None:
        super().__init__()
        dw = block.dw[0]
        assert isinstance(dw, nn.Conv2d)
        c = dw.in_channels
        w, b = _fold(block.dw)
        self.dw = _conv(w, b, stride, groups=c)
        w, b = _fold(block.pw)
        self.pw = _conv(w, b)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(self.pw(F.relu(self.dw(x))))


class _SplitDecoder(nn.Module):
    """``DWPW(cat(up(y), skip))`` without the concatenation: two depthwise convs, two pointwise summed."""

    def __init__(self, block: DWPW, c_up: int) -> None:
        super().__init__()
        w, b = _fold(block.dw)
        c_skip = w.shape[0] - c_up
        self.dw_up = _conv(w[:c_up], b[:c_up], groups=c_up)
        self.dw_skip = _conv(w[c_up:], b[c_up:], groups=c_skip)
        w, b = _fold(block.pw)
        self.pw_up = _conv(w[:, :c_up], None)
        self.pw_skip = _conv(w[:, c_up:], b)

    def forward(self, y: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
        a = F.relu(self.dw_up(_up2(y)))
        s = F.relu(self.dw_skip(skip))
        return F.relu(self.pw_up(a) + self.pw_skip(s))


class ConcatFreeDRMNet(nn.Module):
    """Exactly the function of a trained ``DRMNet`` in eval mode, in the graph shape that is exported."""

    def __init__(self, model: DRMNet) -> None:
        super().__init__()
        self.in_channels = model.in_channels
        w, b = _fold(model.stem)
        self.stem = _conv(w, b)
        self.encoder = nn.ModuleList([_FoldedDWPW(blk, 2) for blk in model.encoder])  # type: ignore[arg-type]
        c_up = ENCODER_CHANNELS[-1]
        dec = []
        for blk, ch in zip(model.decoder, DECODER_CHANNELS, strict=True):
            dec.append(_SplitDecoder(blk, c_up))  # type: ignore[arg-type]
            c_up = ch
        self.decoder = nn.ModuleList(dec)
        self.head = _conv(
            model.head.weight.detach(), model.head.bias.detach() if model.head.bias is not None else None
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        feats = [F.relu(self.stem(x))]
        for block in self.encoder:
            feats.append(block(feats[-1]))
        y = feats[-1]
        for block, skip in zip(self.decoder, reversed(feats[:-1]), strict=True):
            y = block(y, skip)
        return torch.sigmoid(self.head(y))


def fold_for_inference(model: DRMNet) -> ConcatFreeDRMNet:
    """The exported, concat-free, batch-norm-folded equivalent of ``model`` (eval-mode semantics)."""
    folded = ConcatFreeDRMNet(model)
    folded.eval()
    return folded
