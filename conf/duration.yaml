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
# Label fields left out of the inputs (src/vsynth/duration/model.py:LABEL_FIELDS). GRID's phrase is
# its six-word sentence, shorter only where the speaker paused mid-sentence, so its phrase counts
# taught the model "a short phrase is slow" and "a long one fast" (typed sentences of 4 words at
# 0.72 of the speaker's rate, with commas 1.2 times it): without them the dev phone RMSE is 60.0 ms
# against 60.8 (issue 39, docs/fidelity.md). A corpus whose phrases vary (read paragraphs) may keep them.
ignore_fields: [phrase_syls, phrase_words]
