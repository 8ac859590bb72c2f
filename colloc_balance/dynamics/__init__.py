"""Symbolic dynamics of a model (CasADi, formulation sections 2-3): the multibody equations
(``multibody``), the feet-on-platform constraints of 3D models (``constraints``), ground contact and
centre of pressure (``contact``), passive joint moments (``passive``), Hill-type muscle contraction
(``muscle``) and activation dynamics (``activation``), assembled by ``system.build_dynamics``."""
