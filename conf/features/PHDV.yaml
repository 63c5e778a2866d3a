# the phoneme + DV system: every feature of Table 1
# Feature groups: src/vsynth/features/frames.py (ALL_GROUPS).
groups:
  - ph_window
  - ph_position
  - ph_number
  - ph_span
  - ph_acoustic
  - ph_context
  - syl_ph
  - word
  - phrase
  - utterance
  - dv_window
  - dv_position
  - dv_number
  - dv_span
  - dv_context
  - dv_phones
  - syl_dv
