# A small DV predictor for the recipe test on a dozen synthetic utterances.
base: ../../conf/dvpred.yaml
hidden_layers: 1
hidden_units: 32
epochs: 3
folds: 2
prior_scale: [1.0]
duration_weight: [3.0, 6.0]
transition_weight: [0.0]
segment_bonus: [0.0]
