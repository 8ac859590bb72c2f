# Set 1, CoM only, under delayed feedback plus a feedforward term (formulation section 12): each excitation
# after the delay is the law of the sensed signals plus a free open-loop part, which pays its own effort
# (feedforward_weight x the activation effort's weight and scale). Splits the response into a feedback and
# a feedforward part; weight 0 gives the open-loop problem again, a large weight tends to pure feedback.
extends: set1_com.yaml
case: set1_com_feedforward
control:
  mode: delayed_feedback
  feedforward: free
  feedforward_weight: 1.0
