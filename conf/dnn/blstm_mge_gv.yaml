# blstm_mge.yaml with a term against over-smoothing in its MGE epochs: the mean squared log ratio of
# each generated trajectory's variance over the utterance to the tracked one's, weighted 0.1
# (src/vsynth/dnn/mge.py:generation_terms). On GRID s1 it brings the GV ratio from 0.81 to 1.00 at
# a cost of 0.003 in dev correlation (docs/fidelity.md, "Sequence models"), so the default stays
# without it; ./run.sh --seq-confs "conf/dnn/blstm_mge.yaml conf/dnn/blstm_mge_gv.yaml" trains both.
base: blstm_mge.yaml
variance_weight: 0.1
