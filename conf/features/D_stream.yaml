# system D (PH) as a stream: each frame made from the input up to 160 ms ahead of it (issue 43).
# Trained on inputs bounded so (src/vsynth/features/frames.py: bound_lookahead): the next phones of
# words not yet begun read as silence, the phrase's counts as 0 until the next phrase's first word
# has begun, the utterance's until its last unit has, the unit window cut past the look-ahead.
# Of the 160 ms the sliding-window MLPG (src/vsynth/mlpg.py: StreamingMLPG) takes 70: 40 ms of outputs
# ahead of each 40 ms block it gives out (30 ms of which its first frame waits for), its window's future
# held at its last prediction for 200 ms; the inputs get the other 90 ms. Chosen on dev among 30, 40, 60
# ms for the MLPG (GRID s1 dev correlation 0.712, 0.713, 0.713: within one network's noise; docs/live.md).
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
window_ms: 160  # reach of the unit window each side of the frame: K = 33 frames at 100 fps
lookahead_ms: 160
mlpg_lookahead_ms: 40
mlpg_block_ms: 40
mlpg_hold_ms: 200
