# The live variant of tests/data/acoustic_tiny.yaml (conf/acoustic/live.yaml's settings).
base: acoustic_tiny.yaml
normalisation: causal
deltas: 0
lookahead_ms: 40
stream_ahead: 1
bidirectional: false
frames_per_step: 2
max_epochs: 6
