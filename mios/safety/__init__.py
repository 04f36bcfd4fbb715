"""mios.safety."""
