# Thangthai et al. (2016), Table 2, system A: centre phoneme and acoustic class (+ segment..utterance levels)
# Feature groups: src/vsynth/features/frames.py (ALL_GROUPS).
groups:
  - ph_centre
  - ph_acoustic
  - ph_context
  - syl_ph
  - word
  - phrase
  - utterance
