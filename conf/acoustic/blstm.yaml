# The acoustic model (issue 45): the speaker's mouth from the sound itself. Kaldi's log-mel
# filterbank (src/vsynth/acoustic/features.py) with deltas, normalised per utterance, into the
# sequence-models issue's BLSTM (conf/dnn/blstm.yaml's shape), trained on the clean recordings and
# augmented copies of each (src/vsynth/acoustic/augment.py). src/vsynth/acoustic/model.py:AcousticConfig
# documents the features' and augmentation's settings, src/vsynth/dnn/seqconfig.py:SeqConfig the network's.
# Features
normalisation: utterance   # per-utterance mean and variance of each bin
num_bins: 40
low_freq: 20
high_freq: 0               # the Nyquist frequency (8 kHz)
deltas: 2                  # Kaldi's add-deltas: static + delta + delta-delta
max_seconds: 600           # a longer recording is refused offline (the live variant streams any length)
# Augmentation: copies of each training recording, each with its own draws
copies: 1                  # one augmented copy of each recording (three: dev correlation 0.711, three times the training)
augment_seed: 0
speeds: [0.9, 1.0, 1.1]    # Kaldi's 3-way speed perturbation (the AAM targets warped with it)
shift_prob: 0.7            # pitch and formant shift at the same tempo
shift_range: [0.8, 1.3]    # its factor, log-uniform (0.8: lower; 1.3: a higher, shorter voice)
vtlp_prob: 0.5             # formants alone (VTLN warp of the mel banks)
vtlp_range: [0.88, 1.12]
noise_prob: 0.4            # white or pink noise
snr_range: [10, 30]        # dB over the speech frames
reverb_prob: 0.3           # a synthetic room
rt60_range: [0.15, 0.6]    # s
telephone_prob: 0.15       # the band cut at 4 kHz (8 kHz audio)
# Network
model: rnn
cell: lstm
bidirectional: true
layers: 2
input_units: 256
hidden_units: 128          # each way
frames_per_step: 4         # four 10 ms frames a step
dropout: 0.1
loss: mse
learning_rate: 0.001       # Adam
batch_utts: 16
max_epochs: 10
patience: 2
min_delta: 0.0001
grad_clip: 1.0
seed: 0
threads: 1
