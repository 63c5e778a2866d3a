# The network of Thangthai et al. (2016), section 5: 3 x 3000 tanh units, SGD lr 0.1, momentum 0.9, batch 100,
# dropout 0.5, up to 100 epochs. Hours on a CPU: ./run.sh --stage 8 --dnn-conf conf/dnn/paper_3x3000.yaml
# --dnn-systems PHDV trains exp/dnn_PHDV_paper_3x3000.
base: default.yaml
hidden_units: 3000
max_epochs: 100
patience: 5
