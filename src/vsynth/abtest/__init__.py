"""The seed's subjective A/B test: packaging, a web page that serves it, its votes and their analysis."""
