# soft transitivity (thesis 3.5.2): inferred labels weigh lambda = 0.8
transitive_weight: 0.8
