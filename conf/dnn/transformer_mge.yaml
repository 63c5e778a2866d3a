# transformer.yaml refined by minimum generation error, as blstm_mge.yaml refines the BLSTM: 14 epochs
# on the frame MSE (transformer.yaml's budget; its dev loss was still falling), then, from the best of
# them, the loss on the MLPG trajectory at a tenth of the learning rate, up to 20 epochs in all
# (docs/fidelity.md, "Sequence models": dev 0.778, the frame-MSE Transformer 0.776).
base: transformer.yaml
loss: mge
max_epochs: 20
mse_epochs: 14
mge_learning_rate: 0.0001
