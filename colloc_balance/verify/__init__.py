"""Re-checking an optimum by forward simulation (formulation section 8): the explicit dynamics and
their integration under the optimum's excitations (``simulate``), finite-horizon LQR gains along it
(``lqr``), the stabilised replay under those gains (``tracking``, ``stabilised``) and the verdicts
(``checks``)."""
