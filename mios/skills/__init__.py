"""mios.skills."""
