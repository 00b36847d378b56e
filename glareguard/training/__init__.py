"""DRM-Net training: model, dataset, train loop, ONNX export.

This is the only package that imports torch, and only inside its submodules: importing
``glareguard.training`` itself stays torch-free so ``arch`` (weight and FLOP counts) works without it.
"""
