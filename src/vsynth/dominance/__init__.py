"""The Cohen–Massaro dominance model of coarticulation (stage 18), its parameters sampled by emcee."""
