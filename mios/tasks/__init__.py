"""mios.tasks."""
