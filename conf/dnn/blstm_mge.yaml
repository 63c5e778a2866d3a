# The BLSTM of blstm.yaml refined by minimum generation error (Wu & Wang 2006): 8 epochs on the frame
# MSE (blstm.yaml's best dev epoch on GRID s1), then, from the best of them, the loss taken on the MLPG
# trajectory of its outputs (src/vsynth/dnn/mge.py), the error the scores measure, at a tenth of the
# learning rate, with early stopping on the dev trajectory error. MGE from the first epoch overfits
# sooner and scores lower on dev (docs/fidelity.md, "Sequence models").
base: blstm.yaml
loss: mge
mse_epochs: 8
mge_learning_rate: 0.0001
