# Settings of the embedded synthetic corpus (local/synthetic). Every key is optional; the defaults are
# those of src/vsynth/synthetic/corpus.py:SyntheticConfig. The word lists and templates can be replaced too
# (keys "slots" and "templates"); every word must be in CMUdict.
num_utts: 300            # utterances (./run.sh --synthetic-num-utts overrides)
seed: 1                  # seed of sentences, durations, motion and noise (--synthetic-seed overrides)
frame_rate: 25.0         # video frames per second, like GRID
pause_probability: 0.5   # chance of a pause at a template's phrase break (phrases exist)
duration_jitter: 0.2     # sigma of the log-normal jitter of phone durations
head_translation_px: 3.0 # amplitude of the slow head motion
head_rotation_deg: 1.5
head_scale: 0.015
lighting_drift: 0.05     # relative amplitude of the slow brightness drift
sensor_noise: 2.5        # std of the Gaussian sensor noise, grey levels
annotated_frames_per_utt: 3  # frames per utterance written as iBUG .pts annotations
test_fraction: 0.1
dev_fraction: 0.1
crf: 18                  # H.264 constant rate factor
