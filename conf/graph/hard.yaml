# How answers become training labels. hard: the whole transitive closure, each inferred pair
# labelled like an answer (weight 1). The other options are the thesis's mitigations for noisy
# teachers (section 3.5.2); compare them with: -m graph=hard,soft,depth2,ratings teacher=mistake
transitive_weight: 1.0        # lambda: weight of inferred (transitive) labels
max_depth: null               # export inferred pairs joined by at most this many direct edges
propagation: closure          # closure | ratings (Bradley-Terry ratings give inferred pairs soft labels)
rating_prior: 1.0             # precision of the ratings' Gaussian prior (larger: softer labels)
reask_contradictions: false   # ask again about an answer that contradicts the closure (costs a query)
equal_closure: true          # "equal" answers join tie classes the closure reasons over (a = b > c: a > c)
