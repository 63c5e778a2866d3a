# Letter-to-sound (stage 10; src/vsynth/text/g2p.py:G2PConfig documents each setting): a joint-sequence
# (graphone) n-gram trained on CMUdict, for the words CMUdict lacks. Fixed a priori, not tuned on the
# held-out words it is scored on.
order: 7          # graphone n-gram order (Phonetisaurus' default range is 7-8)
iterations: 8     # alignment EM iterations (the log-likelihood has settled by then)
beam: 10          # decoding hypotheses kept per letter
min_count: 2      # graphones seen once are not proposed at decoding
heldout: 0.02     # 2% of CMUdict's alphabetic words (about 2,500) never seen in training, for the error rates
eval_words: 0     # score all held-out words
max_words: 0      # train on every other word
seed: 0
