# Dynamic visemes (stage 4; src/vsynth/dv/learn.py:DvConfig documents each setting).
num_classes: 160       # the paper's N
signal: speed          # boundaries at speed minima of the leading AAM parameters (acceleration - -> +)
speed_params: 5        # leading AAM parameters whose speed is the signal
parameter: 0           # with signal: parameter, the AAM parameter whose acceleration changes sign
smooth: 2.0            # Gaussian smoothing of the signal, frames at 100 fps
min_length: 4          # shortest gesture, frames (40 ms)
length: 10             # frames each gesture is resampled to before clustering
num_params: 30         # AAM parameters describing a gesture
duration_weight: 3.0   # weight of the z-normalised log duration against the trajectory (whose dimensions average unit variance)
seed: 0                # seed of the k-means
restarts: 3            # k-means restarts, the best by inertia is kept
