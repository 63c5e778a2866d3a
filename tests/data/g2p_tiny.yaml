# A small letter-to-sound model for the tests: 6,000 training words, order 5, 300 held-out words scored.
base: ../../conf/g2p.yaml
order: 5
max_words: 6000
eval_words: 300
