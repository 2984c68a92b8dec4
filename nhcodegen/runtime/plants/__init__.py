"""Plants a sampled-data controller drives: the generated model's own dynamics, or a physics engine."""
