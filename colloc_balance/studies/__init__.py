"""Many solves: one case end to end (``case``), sweeps in continuation order across worker
processes (``sweep``), continuation along one weight (``continuation``), parameter sensitivity
(``sensitivity``) and populations of scaled models (``population``)."""
