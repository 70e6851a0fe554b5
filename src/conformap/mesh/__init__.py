"""The mesh and its measures: geometry, projections, distortion, checks, preparation, repair, orderings."""
