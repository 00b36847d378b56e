"""The DRM-Net layout of the paper's Table I, as plain data, with weight and FLOP counts.

Pure Python (no torch) so ``glareguard model info`` and the tests can count the architecture without
the training extra. The torch module in ``model.py`` is built from the same constants and a test checks
that both counts agree.

Layout (input H x W, both divisible by 16):

- stem: 3x3 conv, ``in_channels`` -> 16, stride 1
- enc1..enc4: depthwise 3x3 stride 2 + pointwise 1x1, 16 -> 32 -> 64 -> 96 -> 128
- dec0..dec3: bilinear x2 upsampling, concatenation with the encoder feature of the same size,
  depthwise 3x3 + pointwise 1x1 down to 96 -> 64 -> 32 -> 16 (dec3's skip is the stem)
- head: 1x1 conv 16 -> 1 + sigmoid

Counted "weights" are convolution kernels only (no biases, no batch-norm affine terms), the way the
paper's Table I counts them: 720 + 22,864 + 40,336 + 16 = 63,936 for 5 input channels (the paper
prints 61,936; its stem, encoder and head figures match exactly, its decoder figure is 2,000 lower).
FLOPs = 2 x multiply-accumulates of the convolutions (upsampling, activations and adds not counted).
"""

from __future__ import annotations

from dataclasses import dataclass

STEM_CHANNELS = 16
ENCODER_CHANNELS: tuple[int, ...] = (32, 64, 96, 128)
DECODER_CHANNELS: tuple[int, ...] = (96, 64, 32, 16)
INPUT_HEIGHT = 240
INPUT_WIDTH = 320
DOWNSAMPLE = 16  # four stride-2 stages: H and W must be multiples of this
PAPER_WEIGHTS = 61_936


@dataclass(frozen=True)
class ConvSpec:
    """One convolution: name, channels, kernel, groups and the output resolution divisor."""

    name: str
    in_channels: int
    out_channels: int
    kernel: int
    groups: int
    stride_divisor: int  # output resolution = input resolution / stride_divisor

    @property
    def weights(self) -> int:
        return self.out_channels * (self.in_channels // self.groups) * self.kernel * self.kernel


def conv_specs(in_channels: int = 5) -> list[ConvSpec]:
    """Every convolution of DRM-Net in forward order (concatenated decoder inputs as one conv)."""
    specs = [ConvSpec("stem", in_channels, STEM_CHANNELS, 3, 1, 1)]
    prev = STEM_CHANNELS
    for i, ch in enumerate(ENCODER_CHANNELS):
        div = 2 ** (i + 1)
        specs.append(ConvSpec(f"enc{i + 1}.dw", prev, prev, 3, prev, div))
        specs.append(ConvSpec(f"enc{i + 1}.pw", prev, ch, 1, 1, div))
        prev = ch
    skips = (*reversed(ENCODER_CHANNELS[:-1]), STEM_CHANNELS)  # 96, 64, 32, 16
    for i, (ch, skip) in enumerate(zip(DECODER_CHANNELS, skips, strict=True)):
        div = 2 ** (len(ENCODER_CHANNELS) - 1 - i)
        cat = prev + skip
        specs.append(ConvSpec(f"dec{i}.dw", cat, cat, 3, cat, div))
        specs.append(ConvSpec(f"dec{i}.pw", cat, ch, 1, 1, div))
        prev = ch
    specs.append(ConvSpec("head", prev, 1, 1, 1, 1))
    return specs


def count_weights(in_channels: int = 5) -> int:
    """Convolution weights of DRM-Net (63,936 for the 5-channel model)."""
    return sum(s.weights for s in conv_specs(in_channels))


def count_macs(in_channels: int = 5, height: int = INPUT_HEIGHT, width: int = INPUT_WIDTH) -> int:
    """Multiply-accumulates of all convolutions for one ``height`` x ``width`` frame."""
    if height % DOWNSAMPLE or width % DOWNSAMPLE:
        raise ValueError(f"DRM-Net input must be a multiple of {DOWNSAMPLE}, got {height}x{width}")
    total = 0
    for s in conv_specs(in_channels):
        pixels = (height // s.stride_divisor) * (width // s.stride_divisor)
        total += pixels * s.weights
    return total


def count_gflops(in_channels: int = 5, height: int = INPUT_HEIGHT, width: int = INPUT_WIDTH) -> float:
    """Theoretical GFLOPs per frame (2 x MACs / 1e9): 0.689 at 320x240."""
    return 2.0 * count_macs(in_channels, height, width) / 1e9
