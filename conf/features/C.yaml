# system C: A + phonetic window context (K=33, which holds the centre) and forward span
# Feature groups: src/vsynth/features/frames.py (ALL_GROUPS).
groups:
  - ph_window
  - ph_span
  - ph_acoustic
  - ph_context
  - syl_ph
  - word
  - phrase
  - utterance
window_ms: 160  # reach of the unit window each side of the frame: K = 33 frames at 100 fps
