# ask the teacher again when an answer contradicts the closure (each re-ask costs a query)
reask_contradictions: true
