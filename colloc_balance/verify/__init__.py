"""The stabilised forward re-check of formulation section 8: finite-horizon LQR gains along an optimum
(``lqr``) and the replay of the explicit dynamics under those gains (``tracking``)."""
