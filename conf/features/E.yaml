# system E: D without the acoustic class
# Feature groups: src/vsynth/features/frames.py (ALL_GROUPS).
groups:
  - ph_window
  - ph_position
  - ph_number
  - ph_span
  - ph_context
  - syl_ph
  - word
  - phrase
  - utterance
