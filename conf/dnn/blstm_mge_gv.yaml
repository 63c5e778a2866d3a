# blstm_mge.yaml with a stronger term against over-smoothing in its MGE epochs: the mean squared log
# ratio of each generated trajectory's variance over the utterance to the tracked one's, weighted 0.1
# (src/vsynth/dnn/mge.py:generation_terms) where the default weighs it 0.02. On GRID s1 it brings the
# GV ratio to 0.98-1.00 at a cost of 0.001-0.003 in dev correlation and more RMSE with means removed
# (docs/fidelity.md, "Sequence models" and "Lips that close and open"), so the default keeps the
# smaller weight; ./run.sh --seq-confs "conf/dnn/blstm_mge.yaml conf/dnn/blstm_mge_gv.yaml" trains both.
base: blstm_mge.yaml
variance_weight: 0.1
