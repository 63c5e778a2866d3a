"""The HSMM baseline of stage 8 (five-state hidden semi-Markov models, HTS-style)."""
