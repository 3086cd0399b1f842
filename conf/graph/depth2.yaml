# closure depth cap: only pairs joined through at most one intermediate segment are inferred
defaults:
  - hard
  - _self_
max_depth: 2
