"""The ROS 2 / Foxglove / MCAP relay service: glareguard wire topics out to other ecosystems."""
