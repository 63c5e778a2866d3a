# Bilabial closures committed to after synthesis (src/vsynth/aam/closures.py; issue 41): a logistic
# gate trained on the training track's closures picks the bilabials that close; at those the closure
# target is blended in, the others are moved to the opening of which the network's output is the
# mixture. Chosen on GRID s1's dev set (docs/fidelity.md, "Lips that close and open": the setting of
# the highest dev correlation that closes >= 80% of the track's share of bilabials and keeps their
# aperture within 5% of the track's): threshold 0.3, weight 1, width 0.3, commit 1.
threshold: 0.3   # the gate's probability at which a bilabial closes
weight: 1.0      # how far a closing bilabial's centre goes to the closure target (1: all the way)
width: 0.3       # the blend's Gaussian: its standard deviation as a share of the phone's duration
commit: 1.0      # the others moved by commit * p / (1 - p) away from the closure (0: left as they are)
l2: 1.0          # the gate's L2 penalty (standardised inputs)
position: centre # where the blend is centred: the phone's centre, or "learnt": where in such a phone the
                 # training closures' most closed frame lies (15% into a clip's first bilabial on GRID s1).
                 # learnt costs no correlation but closes none at the centres the articulation table
                 # reads (docs/fidelity.md, "Which bilabials close")
