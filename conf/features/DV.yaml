# the dynamic-viseme system: every DV feature of Table 1
# Feature groups: src/vsynth/features/frames.py (ALL_GROUPS).
groups:
  - dv_window
  - dv_position
  - dv_number
  - dv_span
  - dv_context
  - dv_phones
  - syl_dv
  - word
  - phrase
  - utterance
