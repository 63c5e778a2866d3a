# transformer.yaml trained by minimum generation error (the loss on the MLPG trajectory).
base: transformer.yaml
loss: mge
