# The live acoustic model (issue 45): conf/acoustic/blstm.yaml's features and augmentation, causal.
# It normalises as it hears (the mean and variance of the frames so far, started from the training
# set's: src/vsynth/acoustic/features.py:CausalCmvn), reads its input lookahead_ms ahead of its
# output through a unidirectional LSTM two frames a step (the step's first frame hears its second),
# and the streaming MLPG waits stream_ahead frames: 60 + 10 + 30 = 100 ms of look-ahead, the bound
# (src/vsynth/acoustic/model.py). The split was chosen on dev: with 80 ms for the network and 10 for
# the MLPG, the stream lost 0.018 of correlation to the same means through a whole-utterance MLPG (3
# frames for the MLPG: 0.004); 60 + 30 scored 0.693 on dev after 5 epochs against 80 + 10's 0.668.
base: blstm.yaml
normalisation: causal
deltas: 0                  # the deltas' 4 frames of look-ahead are better spent on the shift; the LSTM sees the past
lookahead_ms: 60
stream_ahead: 3
bidirectional: false
frames_per_step: 2
