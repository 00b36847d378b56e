"""The ``glareguard`` console script."""
