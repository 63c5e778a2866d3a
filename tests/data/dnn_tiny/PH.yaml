# A tiny network for tests.
features: PH
hidden_layers: 2
hidden_units: 16
dropout: 0.0
learning_rate: 0.05
momentum: 0.9
batch_size: 32
max_epochs: 4
patience: 10
seed: 0
