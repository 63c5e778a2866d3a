# A tiny sequence model for the recipe test: the BLSTM of conf/dnn/blstm_mge.yaml, small.
base: ../../conf/dnn/blstm_mge.yaml
layers: 1
input_units: 16
hidden_units: 16
frames_per_step: 2
batch_utts: 4
learning_rate: 0.01
max_epochs: 6
mse_epochs: 3
patience: 10
