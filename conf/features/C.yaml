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
