"""mios.skills.library."""
