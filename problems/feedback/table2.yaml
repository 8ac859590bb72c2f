# The study's Table 2 under delayed feedback (formulation section 12): the 23 cases and their continuation.
# `warm_start` names the case whose solution initialises this one; none = default guess.
format: colloc_balance.sweep/1
cases:
  - {problem: set1_com.yaml}
  - {problem: set1_trunk.yaml}
  - {problem: set2_cond1.yaml, warm_start: set1_com_feedback}
  - {problem: set2_cond2.yaml, warm_start: set2_cond1_feedback}
  - {problem: set2_cond3.yaml, warm_start: set2_cond2_feedback}
  - {problem: set2_cond4.yaml, warm_start: set2_cond3_feedback}
  - {problem: set2_cond5.yaml, warm_start: set2_cond4_feedback}
  - {problem: set2_cond6.yaml, warm_start: set2_cond5_feedback}
  - {problem: set2_cond7.yaml, warm_start: set2_cond6_feedback}
  - {problem: set3_low_cond1.yaml, warm_start: set2_cond1_feedback}
  - {problem: set3_low_cond2.yaml, warm_start: set2_cond2_feedback}
  - {problem: set3_low_cond3.yaml, warm_start: set2_cond3_feedback}
  - {problem: set3_low_cond4.yaml, warm_start: set2_cond4_feedback}
  - {problem: set3_low_cond5.yaml, warm_start: set2_cond5_feedback}
  - {problem: set3_low_cond6.yaml, warm_start: set2_cond6_feedback}
  - {problem: set3_low_cond7.yaml, warm_start: set2_cond7_feedback}
  - {problem: set3_high_cond1.yaml, warm_start: set2_cond1_feedback}
  - {problem: set3_high_cond2.yaml, warm_start: set2_cond2_feedback}
  - {problem: set3_high_cond3.yaml, warm_start: set2_cond3_feedback}
  - {problem: set3_high_cond4.yaml, warm_start: set2_cond4_feedback}
  - {problem: set3_high_cond5.yaml, warm_start: set2_cond5_feedback}
  - {problem: set3_high_cond6.yaml, warm_start: set2_cond6_feedback}
  - {problem: set3_high_cond7.yaml, warm_start: set2_cond7_feedback}
