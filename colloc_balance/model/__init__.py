"""The model description (formulation sections 1-2): the YAML model format and its loader
(``schema``: segments, joints, muscles, feet), user overrides of its parameters (``overrides``:
strength, tendon, mass scaling) and the polynomial muscle-path fits (``path_fit``). Plain data and
NumPy only: no CasADi, no OpenSim."""
