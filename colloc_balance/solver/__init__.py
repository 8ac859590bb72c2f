"""Solving the NLP: Ipopt on one mesh with its options and warm starts (``ipopt``), mesh
refinement until two successive meshes agree (``refinement``), the single entry point ``solve.solve``,
and the post-optimal sensitivity of the peaks to model parameters (``local_sensitivity``)."""
