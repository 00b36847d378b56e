"""glareguard: glare-resilient navigation costmaps (DRM-Net + reliability-guided fusion)."""

__version__ = "0.1.0"
