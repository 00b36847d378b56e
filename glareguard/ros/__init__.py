"""ROS 2 interop without a ROS installation: CDR messages, REP-2011 type hashes, rmw_zenoh wire names.

Everything here except ``bridge.py`` is pure (no zenoh import), so it is tested byte by byte against
independent decoders. ``bridge.py`` puts the messages on a Zenoh network the way rmw_zenoh does.
"""
