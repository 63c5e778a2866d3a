# Phone duration model (stage 10; src/vsynth/duration/model.py:DurationConfig documents each setting):
# a feed-forward network from each phone's full-context label (no DV field) to its duration.
hidden_layers: 2
hidden_units: 256
dropout: 0.1
learning_rate: 0.001   # Adam
batch_size: 128
max_epochs: 60
patience: 8            # epochs without a better dev RMSE before stopping; the best epoch is kept
seed: 0
threads: 1
frame_rate: 100        # durations in 10 ms frames, the labels' grid
min_frames: 3          # shortest phone placed (the aligner's three HMM states at 10 ms)
