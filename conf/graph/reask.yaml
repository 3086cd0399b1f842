# ask the teacher again when an answer contradicts the closure (each re-ask costs a query)
defaults:
  - hard
  - _self_
reask_contradictions: true
