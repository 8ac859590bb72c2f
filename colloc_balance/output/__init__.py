"""What a user reads: a solved case's folder (``results``: summary.json, CSV, OpenSim
.sto/.mot, the figure), its animation (``animation``) and web page (``html``), study reports
(``report``), the terminal text of a case (``terminal``), a feedback case's gains and signal contributions
(``feedback_figures``) and the checks on an output folder before a long run writes to it (``folders``)."""
