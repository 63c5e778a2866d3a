# The small AAM, modelling at 50 fps: the recipe test runs every stage at a rate other than the
# shipped 100 fps (on tests/data/synthetic_50fps.yaml's corpus, filmed at 50 fps).
base: aam_tiny.yaml
frame_rate: 50
