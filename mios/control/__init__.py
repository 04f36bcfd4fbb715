"""mios.control."""
