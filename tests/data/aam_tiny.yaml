# A small AAM for the recipe test on a dozen synthetic utterances.
base: ../../conf/aam.yaml
num_frames: 20
dim: 10
max_videos: 10
