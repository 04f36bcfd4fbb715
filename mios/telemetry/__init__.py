"""mios.telemetry."""
