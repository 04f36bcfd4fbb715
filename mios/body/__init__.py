"""mios.body."""
