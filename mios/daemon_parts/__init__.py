"""Pieces of the daemon (``mios serve``): the RobotService implementation, scene objects, logging."""
