# probabilistic closure (thesis 3.5.2): Bradley-Terry ratings fitted (MAP, Gaussian prior) on the
# direct and the contradicted answers label each inferred pair with P(loser preferred)
propagation: ratings
