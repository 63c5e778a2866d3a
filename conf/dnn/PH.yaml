# System PH (features: conf/features/PH.yaml) with the default CPU network: 3 x 256 tanh units.
# The seed used 3 x 3000 (paper_3x3000.yaml) and found 5 x 3000 best (paper_5x3000.yaml); on 2 CPU
# cores with ~230k training frames per epoch, 256 units keep a system to a couple of minutes.
features: PH
hidden_layers: 3
hidden_units: 256
dropout: 0.5
learning_rate: 0.1
momentum: 0.9
batch_size: 100
max_epochs: 15
patience: 3
seed: 0
