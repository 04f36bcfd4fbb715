"""mios.core."""
