"""Physics of a drum stroke: stick geometry, grip profiles, the hybrid bounce model."""
