# How answers become training labels. hard: the whole transitive closure, each inferred pair
# labelled like an answer (weight 1): the defaults of pref_torchrl.config.schema.GraphConfig
# (transitive_weight, max_depth, propagation, rating_prior, reask_contradictions, equal_closure).
# The other options are the thesis's mitigations for noisy teachers (section 3.5.2); compare them
# with: -m graph=hard,soft,depth2,ratings teacher=mistake
