"""Training: target builders, losses, Lightning modules and the training entry point."""
