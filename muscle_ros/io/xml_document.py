"""XML documents (URDF, OpenSim) read with expat into ElementTree, with each
element's line, refusing DOCTYPE and entity declarations (never expanded)."""
from __future__ import annotations

import xml.etree.ElementTree as ET
from xml.parsers import expat

__all__ = ["parse_document"]


def parse_document(text, lines: dict, error, doctype_refusal: str) -> ET.Element:
    """The root element of ``text`` (str or bytes); ``lines`` gets {element: line}.

    error(detail, line, column) -> the exception to raise (the caller's, with its
    document); doctype_refusal: what follows ``<!DOCTYPE name> is not allowed: ``.
    """
    builder = ET.TreeBuilder()
    parser = expat.ParserCreate()

    def start(tag, attrs):
        lines[builder.start(tag, attrs)] = parser.CurrentLineNumber

    def doctype(name, *_):
        raise error(f"<!DOCTYPE {name}> is not allowed: {doctype_refusal}",
                    parser.CurrentLineNumber, None)

    def entity(name, *_):  # only reachable inside a DOCTYPE; kept as a second lock
        raise error(f"<!ENTITY {name}> is not allowed: entities are not expanded",
                    parser.CurrentLineNumber, None)

    parser.StartElementHandler = start
    parser.EndElementHandler = builder.end
    parser.CharacterDataHandler = builder.data
    parser.StartDoctypeDeclHandler = doctype
    parser.EntityDeclHandler = entity
    try:
        parser.Parse(text, True)
    except expat.ExpatError as exc:
        raise error(f"malformed XML: {expat.ErrorString(exc.code)}", exc.lineno,
                    exc.offset + 1) from None
    return builder.close()
