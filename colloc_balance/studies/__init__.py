"""Many solves: one case end to end (``case``), sweeps in continuation order (``sweep``) on local worker
processes or a Dask cluster (``backends``), continuation along one weight (``continuation``), parameter
sensitivity (``sensitivity``), populations of scaled models (``population``) and families of profiles under one
feedback law (``family``)."""
