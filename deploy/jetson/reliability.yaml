# Reliability service on a Jetson (Orin Nano/NX, JetPack 6): DRM-Net through ONNX Runtime's TensorRT
# provider, CUDA for any node TensorRT does not take, CPU last. Needs the onnxruntime-gpu wheel built
# for JetPack (docs/deploy.md, "Installing on a Jetson"); the service refuses to start, naming the
# providers it has, when one listed here is missing.
# `glareguard service reliability --config deploy/jetson/reliability.yaml` (the systemd drop-in in this
# folder does that and adds the robot's bus settings).
robot_id: robot
bus:
  mode: client
  connect: ["tcp/127.0.0.1:7447"]
model: drm_net       # the paper's 320x240 input: TensorRT FP16 serves it in about 6.5 ms (paper)
model_path: null     # an ONNX file of your own instead of `model`
providers: [TensorrtExecutionProvider, CUDAExecutionProvider, CPUExecutionProvider]
threads: 2           # CPU threads only matter for nodes that fall back to the CPU provider
bits: 8
use_temporal: true
