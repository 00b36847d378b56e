# Source service: simulated corridor at severe glare (L2), 30 FPS. `glareguard service source --config deploy/source.yaml`
robot_id: robot
bus:
  config_file: zenoh.json5
  mode: peer
  listen: ["tcp/127.0.0.1:0"]
  connect: ["tcp/127.0.0.1:7447"]
kind: sim            # sim | recording | realsense
rate_hz: 30.0
include_rgb: true
sim:
  scene: corridor    # corridor | glass | window
  glare: L2          # L0 | L1 | L2
  seed: 0
  prerender_frames: 60
recording:
  path: null         # a TUM-layout folder, e.g. ../shared/data/real/cleargrasp-d435
  realtime: true
  loop: false        # glareguard up --source: --loop
realsense:
  width: 848
  height: 480
  fps: 30
