# The seed's network (section 5): 5 x 3000 tanh units (the best of Table 4), SGD lr 0.1, momentum 0.9, batch 100,
# dropout 0.5, up to 100 epochs; on the PH+DV features. Hours on a CPU.
features: PHDV
hidden_layers: 5
hidden_units: 3000
dropout: 0.5
learning_rate: 0.1
momentum: 0.9
batch_size: 100
max_epochs: 100
patience: 5
seed: 0
