"""Training the networks of section 4.1: embedding cache, samples, Lightning modules, the control task."""
