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
window_ms: 160  # reach of the unit window each side of the frame: K = 33 frames at 100 fps
