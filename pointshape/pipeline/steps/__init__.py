"""Pipeline steps, one module per area; each module registers its steps on import."""
