"""The HSMM baseline of stages 8-9 (five-state hidden semi-Markov models, HTS-style)."""
