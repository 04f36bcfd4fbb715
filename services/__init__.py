"""Separate processes that talk to mios daemons only through their public protocols."""
