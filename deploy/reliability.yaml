# Reliability service: DRM-Net through ONNX Runtime. `glareguard service reliability --config deploy/reliability.yaml`
robot_id: robot
bus:
  config_file: zenoh.json5
  mode: peer
  listen: ["tcp/127.0.0.1:0"]
  connect: ["tcp/127.0.0.1:7447"]
model: drm_net       # shipped model: drm_net (paper, 320x240 input) | drm_net_fast (224x128: several cameras on a CPU, docs/model.md)
model_path: null     # an ONNX file of your own instead of `model`
threads: 1           # ONNX Runtime threads; 0: one per core this process may use (at most 4); docs/design.md section 6
bits: 8
use_temporal: true
frame_stride: 1      # a map for 1 frame in every N of each camera (or auto: N from the measured map time); fusion gates the others with it (docs/services.md)
