"""mios.memory."""
