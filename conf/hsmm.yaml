# The HSMM baseline (stage 8; src/vsynth/hsmm/model.py documents the training): five-state
# left-to-right hidden semi-Markov models, one diagonal Gaussian per state over the 90-D AAM
# static + delta + delta-delta stream, explicit Gaussian state durations, decision-tree clustered.
num_states: 5
boundary_margin: 5         # frames a phone's states may reach past its aligned boundaries during
                           # embedded re-estimation (0: held to them; phones under 5 frames then fail)
init_passes: 3             # Viterbi re-segmentation passes of the monophone initialisation
embedded_passes: 3         # monophone embedded re-estimation passes (HSMM forward-backward)
tied_passes: 2             # re-estimation passes of the tied (clustered) models
mdl_factor: 1.0            # MDL: a split must gain more log likelihood than
                           # mdl_factor * (2D / 2) * log(root occupancy), D = 90 (state trees) or 5
                           # (duration tree); above 1 gives smaller trees, below 1 larger ones
min_occupancy: 20.0        # frames (state occupancy) each leaf of a state tree keeps at least
min_duration_occupancy: 10.0  # phone occurrences each leaf of the duration tree keeps at least
var_floor: 0.01            # variance floor, as a fraction of the global variance of each dimension
duration_var_floor: 1.0    # state-duration variance floor, frames^2
gv: false                  # at synthesis, rescale each trajectory about its mean to the training set's
                           # mean per-utterance variance (per dimension) after MLPG: a post-filter, not
                           # HTS's GV-constrained generation (off: the seed's baseline had none)
# The frame rate is the AAM stream's (data/train/frame_rate), and the settings in frames are frames of it.
tolerance: 5               # frames the labels' end and the AAM stream may differ (the last phone is fitted)
min_share: 0.95            # share of the utterances that must get through (the others are named and skipped)
