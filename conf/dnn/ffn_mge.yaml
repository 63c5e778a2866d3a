# The seed's feed-forward network (3 x 256 tanh, as default.yaml) trained by utterance with the
# minimum generation error loss (Wu & Wang 2006): the loss on its MLPG trajectory instead of the frame
# MSE. Adam over batches of whole utterances (the MGE loss needs each utterance's frames together).
model: ffn
hidden_layers: 2      # after the first layer: 3 tanh layers in all, as default.yaml
input_units: 256
hidden_units: 256
dropout: 0.2          # with Adam (the DNN: 0.5 with SGD)
loss: mge
learning_rate: 0.001  # Adam
batch_utts: 16
max_epochs: 14
patience: 3
min_delta: 0.0001
grad_clip: 1.0
seed: 0
threads: 1
