"""Interop with the tools robots already use: rosbag2 / MCAP in, Foxglove out (needs the ``ros`` extra)."""
