# The synthetic corpus filmed at 50 fps, for the recipe test that runs every stage at a modelling rate
# of 50 fps (tests/data/aam_tiny.yaml): the settings in ms (windows, DV lengths) must carry over.
base: ../../conf/synthetic.yaml
frame_rate: 50.0
