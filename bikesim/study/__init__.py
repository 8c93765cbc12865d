"""Studies: batches of synthetic participants, and the gap-acceptance analysis of their trials."""
