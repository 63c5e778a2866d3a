# The best network of Thangthai et al. (2016), Table 4: 5 x 3000 tanh units, otherwise as paper_3x3000.yaml.
base: paper_3x3000.yaml
hidden_layers: 5
