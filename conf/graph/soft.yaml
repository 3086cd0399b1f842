# soft transitivity (thesis 3.5.2): inferred labels weigh lambda = 0.8
defaults:
  - hard
  - _self_
transitive_weight: 0.8
