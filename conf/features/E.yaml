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
window_ms: 160  # reach of the unit window each side of the frame: K = 33 frames at 100 fps
