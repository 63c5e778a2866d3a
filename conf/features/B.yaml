# system B: A + position and number of frames in the phoneme
# Feature groups: src/vsynth/features/frames.py (ALL_GROUPS).
groups:
  - ph_centre
  - ph_position
  - ph_number
  - ph_acoustic
  - ph_context
  - syl_ph
  - word
  - phrase
  - utterance
