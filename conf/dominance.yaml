# The Cohen–Massaro dominance model (stage 8; src/vsynth/dominance/model.py documents the model,
# fit.py the priors and the sampler). Targets per phone, dominance parameters per class below.
# The classes group phones that move the same articulators and resist their neighbours alike; the
# first class's alpha is fixed at 1 (alpha is relative), so put silence first.
classes:
  silence: [sil, sp]
  bilabial: [p, b, m]
  labiodental: [f, v]
  dental_alveolar_fricative: [th, dh, s, z]
  postalveolar: [sh, zh, ch, jh]
  rhotic_glide: [w, r, er]
  rounded_vowel: [uw, uh, ow, oy, ao]
  open_vowel: [aa, ae, aw, ay, ah]
  spread_vowel: [iy, ih, ey, eh, y]
  lingual: [t, d, n, l, k, g, ng, hh]
window: 0.4             # s: a phone's dominance is evaluated this far either side of its centre
                        # (and over its own frames); at the prior's theta it has fallen to e^-4.8
fit_coefficients: 5     # the likelihood covers the first 5 AAM coefficients (those scored); the
                        # targets of all 30 are solved afterwards for the posterior median
fit_utterances: 60      # training utterances the likelihood is evaluated on (seeded choice)
fit_stride: 4           # every 4th frame: 25 fps, the video's own rate (the 100 fps stream is
                        # interpolated from it, so nearer frames are not independent measurements);
                        # the stream's rate is data/train/frame_rate (the synthesis's too)
walkers: 80             # emcee walkers (at least twice the 39 parameters)
steps: 1000             # steps per walker
burn: 300               # steps discarded as burn-in
ridge: 1.0e-6           # of the mean diagonal of A'A, added to it (phones barely seen)
log_alpha_sd: 1.0       # prior: log alpha ~ N(0, 1) (alpha relative to silence's)
log_theta_mean: 2.5     # prior: log theta ~ N(2.5, 1): theta = 12 /s, a time constant of 80 ms at c = 1
log_theta_sd: 1.0
c_min: 0.5              # prior: c ~ U(0.5, 2) (c = 1 in Cohen & Massaro's own fits)
c_max: 2.0
seed: 0
min_share: 0.95         # share of the training utterances that must get through (the others named)
