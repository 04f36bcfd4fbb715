"""mios.interface."""
