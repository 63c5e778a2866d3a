# A handful of DVs for the recipe test on a dozen synthetic utterances.
base: ../../conf/dv.yaml
num_classes: 6
restarts: 2
