"""mios-learn: the learning service (optimisers, fleet engine, knowledge base, metrics)."""
