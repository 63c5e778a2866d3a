# A small Transformer encoder over the frame sequence (issue 40): the DNN's first layer over the
# feature system's inputs (tanh, input_units), a linear projection, sinusoidal positions, pre-norm
# self-attention blocks (ReLU feed-forward), a final layer norm and a linear output of static + delta
# + delta-delta, MLPG as the DNN. src/vsynth/dnn/seqconfig.py:SeqConfig documents every setting.
model: transformer
layers: 3
heads: 4
hidden_units: 128
ff_units: 512
causal: false         # true: each step attends to the past only
input_units: 256
frames_per_step: 4    # four 100-fps frames a step (GRID's video is 25 fps)
dropout: 0.1
loss: mse
learning_rate: 0.001  # Adam
batch_utts: 16
max_epochs: 14
patience: 3
min_delta: 0.0001
grad_clip: 1.0
seed: 0
threads: 1
