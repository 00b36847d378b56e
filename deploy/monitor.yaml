# Monitor: FastAPI on loopback. `glareguard service monitor --config deploy/monitor.yaml`
robot_id: robot
bus:
  config_file: zenoh.json5
  mode: peer
  listen: ["tcp/127.0.0.1:0"]
  connect: ["tcp/127.0.0.1:7447"]
host: 127.0.0.1      # loopback only unless deliberately exposed
port: 8080
expected_services: [source, reliability, fusion]
rgb_overlay: true     # the dashboard draws reliability over the camera image (this host only)
heartbeat_stale_s: 2.0
latency_window_s: 10.0
