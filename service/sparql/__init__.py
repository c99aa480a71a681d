"""``/sparql``: the read-only SPARQL 1.1 Protocol endpoint in front of the triple store."""
