# The sliding-window network of Taylor et al. (2017), "A deep learning approach for generalized speech
# animation": a window of frames in, a window of frames out, the overlapping predictions of each frame
# averaged. They read 11 frames of phone labels at 29.97 fps (about 180 ms each side) and wrote 5 (about
# 70 ms each side), with 3 x 3000 tanh units; here the DNN's first layer over the feature system's inputs
# per frame, taps 30 ms apart over 180 ms each side, 2 x 256 tanh units, 50 ms each side out.
model: window
input_window_ms: 180
input_step_ms: 30
output_window_ms: 50
hidden_layers: 2
hidden_units: 256
input_units: 128
dropout: 0.2
loss: mse
learning_rate: 0.001  # Adam
batch_utts: 16
max_epochs: 14
patience: 3
min_delta: 0.0001
grad_clip: 1.0
seed: 0
threads: 1
