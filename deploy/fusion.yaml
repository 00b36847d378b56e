# Fusion service: RGF costmap (Table II defaults). `glareguard service fusion --config deploy/fusion.yaml`
robot_id: robot
bus:
  config_file: zenoh.json5
  mode: peer
  listen: ["tcp/127.0.0.1:0"]
  connect: ["tcp/127.0.0.1:7447"]
method: drm_rgf
backend: numba
join_wait_s: 0.3             # the longest a frame waits for its reliability map ...
join_wait_periods: 2.0       # ... or this many frame periods if shorter; then it is fused without one
join_wait_min_s: 0.05        # but never less than this
join_wait_latency_factor: 1.5  # nor less than 1.5 x the reliability stage's recent latency (grows under load)
overload: reuse              # a frame without its own map: the newest map within 0.1 s / 5 cm / 3 deg, else not fused
reliability_timeout_s: 1.0   # then: validity gating + slow-down, until maps return
fusion:
  # rule: rate (reliability scales the update rate) or paper (Eq. 3-4, the library default). rate is
  # shipped for fewer collisions at L2 in closed loop, same estimator and gate: the comparison is in
  # docs/evaluation/report.md (numbers in docs/evaluation/results.json, reading in docs/evaluation/README.md).
  rgf: {mode: weighted_gate, lambda_: 0.85, tau_r: 0.3, rule: rate}
  # pane completion (services/fusion/panes.py; off in the library, not the paper's): chosen with the previous
  # model (90.5 % success / 2 collisions against 76.2 % / 3 at L2, Table VI, N = 21); with the model shipped
  # since 2026-12-25 it gains nothing (76.2 % / 2 against 76.2 % / 1 without it); a rig on a 2-core CPU cannot afford it
  # (deploy/multicam.yaml turns it off for `glareguard up --cameras N`; measurements in docs/fusion.md)
  panes: {enabled: true}
  hysteresis: {t_on: 0.7, t_off: 0.5}
  grid: {size_m: 12.0, resolution_m: 0.05}
