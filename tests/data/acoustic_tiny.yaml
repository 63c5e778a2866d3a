# A small acoustic model for the tests (conf/acoustic/blstm.yaml's shape, a few seconds to train).
base: ../../conf/acoustic/blstm.yaml
num_bins: 24
copies: 1
hidden_units: 16
input_units: 32
layers: 1
max_epochs: 3
patience: 2
