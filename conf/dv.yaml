# Dynamic visemes (stage 4; src/vsynth/dv/learn.py:DvConfig documents each setting).
num_classes: 160       # the paper's N
signal: speed          # boundaries at speed minima of the leading AAM parameters (acceleration - -> +)
speed_params: 5        # leading AAM parameters whose speed is the signal
parameter: 0           # with signal: parameter, the AAM parameter whose acceleration changes sign
smooth_ms: 20          # Gaussian smoothing of the signal (sigma), ms: 2 frames at 100 fps
min_length_ms: 40      # shortest gesture, ms: 4 frames at 100 fps (at least one frame at any rate)
length: 10             # frames each gesture is resampled to before clustering
num_params: 30         # AAM parameters describing a gesture
gesture_duration_weight: 3.0  # of a gesture's z-normalised log duration against its trajectory (whose dimensions average unit variance)
seed: 0                # seed of the k-means
restarts: 3            # k-means restarts, the best by inertia is kept
