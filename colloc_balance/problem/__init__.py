"""What is solved (formulation sections 4-7): problem files with their ``extends`` chain,
validation and ``--set`` overrides (``problem_file``), the platform's motion (``perturbation``) and the
cost with its weights and effort measures (``cost``)."""
