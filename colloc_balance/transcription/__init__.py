"""The problem transcribed into one NLP (formulation section 7): collocation schemes
and mesh helpers (``schemes``), the OCP with its variables, bounds and constraints (``ocp``), exact
derivatives assembled per point (``derivatives``), the quiet-standing start (``standing``) and the
figures every solved case reports (``outcomes``)."""
