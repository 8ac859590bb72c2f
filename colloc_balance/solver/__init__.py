"""Solving the NLP: Ipopt on one mesh with its options and warm starts (``ipopt``), mesh
refinement until two successive meshes agree (``refinement``) with its checkpoints (``checkpoint``), the single
entry point ``solve.solve``, the post-optimal sensitivity of an optimum (``local_sensitivity``), a family of
profiles in one NLP with a shared feedback law (``family_nlp``), a feedback solve's own start
(``feedback_start``) and the search for a delayed law that holds quiet standing (``standing_law``)."""
