"""The Cohen–Massaro dominance model of coarticulation (stages 8-9), its parameters sampled by emcee."""
