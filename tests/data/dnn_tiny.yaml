# A tiny network for the recipe test on a dozen synthetic utterances.
base: ../../conf/dnn/default.yaml
hidden_layers: 2
hidden_units: 16
dropout: 0.0
learning_rate: 0.05
batch_size: 32
max_epochs: 4
patience: 10
