# Reliability service: DRM-Net through ONNX Runtime. `glareguard service reliability --config deploy/reliability.yaml`
robot_id: robot
bus:
  config_file: zenoh.json5
  mode: peer
  listen: ["tcp/127.0.0.1:0"]
  connect: ["tcp/127.0.0.1:7447"]
model_path: null     # null: the shipped glareguard/models/drm_net.onnx
threads: 0           # 0: one per core this process may use (at most 4); see glareguard bench overload
bits: 8
use_temporal: true
