"""The project's linked-data model: vocabulary, shapes and mapping as data plus pure code.

Nothing here touches the web framework, the database or the network; the Turtle files in
this package are read with :mod:`importlib.resources`.
"""
