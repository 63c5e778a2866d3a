# DV prediction from the time-aligned phones (stage 5; src/vsynth/dv/predict.py:PredictorConfig
# documents each setting). A frame classifier (the DNN of stage 8 with a softmax over the DVs) and a
# semi-Markov Viterbi decoder with DV durations and bigrams.
features: D            # the classifier's inputs: a PH feature system, conf/features/<name>.yaml
hidden_layers: 2
hidden_units: 256
dropout: 0.2
learning_rate: 0.1     # SGD with momentum, as stage 8
momentum: 0.9
batch_size: 256
epochs: 4
seed: 0
threads: 1
folds: 4               # jackknife folds: the training set's own predicted DVs (matched condition)
max_ms: 600            # longest DV placed, ms: 60 frames at 100 fps (the shortest: conf/dv.yaml's min_length_ms)
log_std_floor: 0.1     # floor of each DV's log-duration standard deviation
# Decoder weights: every combination is tried on dev, the best (frame accuracy + boundary F1) is kept.
prior_scale: [1.0]          # the frame log prior subtracted from the log posteriors, scaled
duration_weight: [3.0, 6.0]  # the DV log-normal duration log density
transition_weight: [0.0, 0.5]  # the DV bigram log probability
segment_bonus: [0.0, 1.0, 2.0]  # added per DV segment
