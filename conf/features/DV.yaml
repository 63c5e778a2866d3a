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
window_ms: 160  # reach of the unit window each side of the frame: K = 33 frames at 100 fps
