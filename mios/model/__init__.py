"""mios.model."""
