# The BLSTM of blstm.yaml with GRU cells (the cell of the check in issue 40). torch's GRU is 2-3x
# slower than its LSTM on these CPUs; same settings otherwise.
base: blstm.yaml
cell: gru
