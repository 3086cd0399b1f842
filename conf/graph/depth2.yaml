# closure depth cap: only pairs joined through at most one intermediate segment are inferred
max_depth: 2
