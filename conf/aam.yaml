# AAM settings (stages 2-3; src/vsynth/aam/config.py documents each and rejects unknown keys).
num_frames: 60          # frames landmarked to build the model, chosen by k-means on mouth thumbnails
frame_step: 5           # candidate frames: every frame_step-th frame of a video
max_videos: 200         # training videos scanned for candidates (a seeded subset)
seed: 0                 # seed of the video subset and the k-means
colour: true            # appearance model in colour (true) or grey (false); fitting always uses grey
shape_variance: 0.98    # share of shape variance kept by the shape PCA
texture_variance: 0.98  # share of appearance variance kept by the appearance PCA
dim: 30                 # size of the combined AAM vector (the paper's 30)
margin: 0.06            # mesh margin around the landmarks' hull, as a share of its radius
max_iterations: 20      # inverse-compositional iterations per frame
tolerance: 0.02         # stop when the shape moves less than this (mean pixels) in an iteration
reinit_factor: 2.0      # re-detect when the fit error exceeds this times the recent median ...
reinit_floor: 4.0       # ... and this absolute RMS residual (grey levels)
frame_rate: 100         # rate of the tracked feature streams (video rate is upsampled)
