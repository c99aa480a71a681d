"""Every RDF namespace the project uses, declared once.

Never redeclare one of these elsewhere: import it from here, and call :func:`bind_all` on
any graph that will be serialised so prefixes are stable.
"""

from __future__ import annotations

from rdflib import Graph, Namespace
from rdflib.namespace import OWL, RDF, RDFS, SH, SKOS, XSD

__all__ = [
    "AAT",
    "CRM",
    "CRMDIG",
    "CRMDIG_FORTH",
    "FISH",
    "HER",
    "OWL",
    "PREFIXES",
    "RDF",
    "RDFS",
    "SH",
    "SKOS",
    "XSD",
    "bind_all",
]

# CIDOC CRM 7.1.x: class and property local names follow that release (E22_Human-Made_Object).
CRM = Namespace("http://www.cidoc-crm.org/cidoc-crm/")
# CRMdig as published alongside CRM 7.1 on cidoc-crm.org; see crmdig_alignment.ttl.
CRMDIG = Namespace("http://www.cidoc-crm.org/extensions/crmdig/")
# The older FORTH namespace for CRMdig, declared equivalent in crmdig_alignment.ttl.
CRMDIG_FORTH = Namespace("http://www.ics.forth.gr/isl/CRMdig/")
# Project terms (properties, classes) and the SKOS concepts of vocabulary.ttl.
HER = Namespace("https://heritage-repository.example/vocab/")
# Getty Art & Architecture Thesaurus.
AAT = Namespace("http://vocab.getty.edu/aat/")
# Historic England FISH Components thesaurus.
FISH = Namespace("http://purl.org/heritagedata/schemes/eh_com/concepts/")

PREFIXES: dict[str, Namespace] = {
    "crm": CRM,
    "crmdig": CRMDIG,
    "crmdig-forth": CRMDIG_FORTH,
    "her": HER,
    "aat": AAT,
    "fish": FISH,
    "skos": Namespace(str(SKOS)),
    "rdf": Namespace(str(RDF)),
    "rdfs": Namespace(str(RDFS)),
    "xsd": Namespace(str(XSD)),
    "owl": Namespace(str(OWL)),
    "sh": Namespace(str(SH)),
}


def bind_all(graph: Graph) -> Graph:
    """Bind the project's prefixes on ``graph``.

    Parameters
    ----------
    graph : rdflib.Graph
        The graph whose namespace manager is updated in place.

    Returns
    -------
    rdflib.Graph
        The same graph, for chaining.
    """
    for prefix, namespace in PREFIXES.items():
        graph.bind(prefix, namespace, override=True, replace=True)
    return graph
