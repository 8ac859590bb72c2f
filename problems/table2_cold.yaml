# The study's 23 cases (Table 2), every case from the default guess (no continuation).
# Measured against the continuation of table2.yaml (2 cores, 2 workers, 50 intervals): 314 s instead
# of 373 s, and a lower objective in 12 cases (by up to 1.4 %, set3_low_cond3), equal in 9, higher
# in 2 (set2_cond1 and set2_cond3, by 0.4 %): the continuation can stay in a worse local optimum.
# Listed longest first (cold solve times of that run), so two workers finish together.
format: colloc_balance.sweep/1
cases:
  - {problem: set3_low_cond7.yaml}
  - {problem: set3_low_cond5.yaml}
  - {problem: set3_low_cond6.yaml}
  - {problem: set3_low_cond4.yaml}
  - {problem: set1_com.yaml}
  - {problem: set3_low_cond1.yaml}
  - {problem: set2_cond7.yaml}
  - {problem: set2_cond6.yaml}
  - {problem: set3_low_cond3.yaml}
  - {problem: set3_low_cond2.yaml}
  - {problem: set2_cond2.yaml}
  - {problem: set2_cond5.yaml}
  - {problem: set2_cond4.yaml}
  - {problem: set2_cond3.yaml}
  - {problem: set3_high_cond7.yaml}
  - {problem: set3_high_cond6.yaml}
  - {problem: set3_high_cond3.yaml}
  - {problem: set2_cond1.yaml}
  - {problem: set3_high_cond4.yaml}
  - {problem: set3_high_cond5.yaml}
  - {problem: set3_high_cond1.yaml}
  - {problem: set3_high_cond2.yaml}
  - {problem: set1_trunk.yaml}
