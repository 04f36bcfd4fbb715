"""mios: a Python successor of MIOS, the robot operating daemon for tactile skills."""

__version__ = "0.1.0"
