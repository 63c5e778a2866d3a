# A bidirectional LSTM over the frame sequence (Fan et al. 2015, "Photo-real talking head with deep
# bidirectional LSTM"), issue 40: the DNN's first layer over the feature system's inputs (tanh,
# input_units), then two BLSTM layers, a linear output of static + delta + delta-delta, MLPG as the DNN.
# src/vsynth/dnn/seqconfig.py:SeqConfig documents every setting; docs/fidelity.md has the studies.
model: rnn
cell: lstm            # torch's LSTM runs 2-3x faster than its GRU on these CPUs (fused kernels)
bidirectional: true
layers: 2
input_units: 256
hidden_units: 128     # each way
frames_per_step: 4    # four 100-fps frames a step: GRID's video is 25 fps (Tacotron's reduction factor)
dropout: 0.1
loss: mse
learning_rate: 0.001  # Adam
batch_utts: 16
max_epochs: 14
patience: 3           # epochs without a better dev loss before stopping
min_delta: 0.0001
grad_clip: 1.0
seed: 0
threads: 1            # stage 8 trains --nj models at once
