# A small dominance fit for the synthetic recipe test (stage 8): three classes, a short chain.
base: ../../conf/dominance.yaml
classes:
  silence: [sil, sp]
  bilabial: [p, b, m]
  other: [aa, ae, ah, ao, aw, ay, ch, d, dh, eh, er, ey, f, g, hh, ih, iy, jh, k, l, n, ng, ow, oy, r, s, sh,
          t, th, uh, uw, v, w, y, z, zh]
fit_utterances: 8
walkers: 24
steps: 60
burn: 20
