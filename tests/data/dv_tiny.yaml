# A handful of DVs for the recipe test on a dozen synthetic utterances.
num_classes: 6
restarts: 2
