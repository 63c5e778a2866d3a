# A small AAM for the recipe test on a dozen synthetic utterances.
num_frames: 20
dim: 10
max_videos: 10
