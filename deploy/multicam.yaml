# A rig of several cameras on one host: `glareguard up --cameras N` with N >= 2 (and `glareguard bench
# pipeline --cameras`) lays these settings over each service's deploy/<service>.yaml; a
# `--set SERVICE:key=value` still wins. One camera never reads this file. Measurements: docs/services.md.
reliability:
  # the paper's 320x240 input serves about one camera at 30 FPS on a 2-core CPU; the same weights at
  # 224x128 serve three (pixel AUPRC 0.957 against 0.959 at stride 1, docs/model.md)
  model: drm_net_fast
fusion:
  fusion:
    # pane completion fits three cameras on a quiet 2-core host with no margin (p99 46-49 ms) and
    # not under load (69-70 % of the frames gated with a busy loop, 77-96 % without it; docs/fusion.md)
    panes: {enabled: false}
