# The BLSTM of blstm.yaml refined by minimum generation error (Wu & Wang 2006): 8 epochs on the frame
# MSE (blstm.yaml's best dev epoch on GRID s1), then, from the best of them, the loss taken on the MLPG
# trajectory of its outputs (src/vsynth/dnn/mge.py), the error the scores measure, at a tenth of the
# learning rate, with early stopping on the dev trajectory error. MGE from the first epoch overfits
# sooner and scores lower on dev (docs/fidelity.md, "Sequence models").
# In the MGE epochs a term against over-smoothing: the mean squared log ratio of each generated
# trajectory's variance over the utterance to the tracked one's (src/vsynth/dnn/mge.py:generation_terms),
# weighted 0.02, chosen on GRID s1's dev set among 0, 0.02, 0.03, 0.04 and 0.1 as the weight of the
# highest dev correlation whose GV ratio reaches 0.8 (issue 41): dev GV 0.74 -> 0.86 at the same
# correlation (0.7394 -> 0.7397); 0.04: 0.91 at -0.004; 0.1: 0.98 (blstm_mge_gv.yaml). docs/fidelity.md,
# "Lips that close and open", section 2.
base: blstm.yaml
loss: mge
mse_epochs: 8
mge_learning_rate: 0.0001
variance_weight: 0.02
# After MLPG, each bilabial is committed to a closure or an opening (conf/closures.yaml,
# src/vsynth/aam/closures.py; issue 41): 0% -> 6.5% of dev's bilabials closed (the track's 6.5%) at
# -0.0035 of dev correlation. The network is the same with or without it.
closures: conf/closures.yaml
