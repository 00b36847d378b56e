"""Running the services: one service in this process (``run_service``) or all of them (``up``)."""
