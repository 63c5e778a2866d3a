# The network and its training for every DNN system (stage 8); a system's inputs are chosen apart
# from it (conf/features/<system>.yaml, run.sh --dnn-systems). src/vsynth/dnn/train.py:DnnConfig has
# no defaults of its own: every value is stated here, and variants take this file as their base.
# The default CPU network is 3 x 256 tanh units. Thangthai et al. (2016) used 3 x 3000 (paper_3x3000.yaml) and
# found 5 x 3000 best (paper_5x3000.yaml); on 2 CPU cores with ~230k training frames per epoch,
# 256 units keep a system to a couple of minutes.
hidden_layers: 3
hidden_units: 256
dropout: 0.5          # the paper's
learning_rate: 0.1    # SGD, the paper's
momentum: 0.9         # the paper's
batch_size: 100       # the paper's
max_epochs: 10        # ten networks of this config train in the default run (A-E, DV, PH+DV, DV and PH+DV on
                      # predicted DVs, PH-stream), which must stay under 30 min on 2 cores; the best dev losses
                      # after 10 and 12 epochs differ by 0.00-0.23% (PH 0.05%; docs/speed.md), after 12 and 15 < 0.2%
patience: 3           # epochs without a better dev loss before stopping
min_delta: 0.0001     # what counts as better
seed: 0               # initial weights, shuffles and dropout masks
threads: 1            # torch threads per system (stage 8 trains --nj systems at once)
